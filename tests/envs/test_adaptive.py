"""The vector env's serial/parallel choice by measured step time (hyperloop_env.envs.adaptive)."""

from __future__ import annotations

import numpy as np
import pytest

from hyperloop_env.envs import adaptive as _adaptive
from hyperloop_env.envs.adaptive import AdaptiveKernel


class FakeClock:
    """perf_counter that the fake kernels advance by their cost."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = FakeClock()
    monkeypatch.setattr(_adaptive.time, "perf_counter", c)
    return c


def _kernels(clock, cost):
    calls = []

    def make(name):
        def k():
            clock.t += cost[name]
            calls.append(name)
            return name

        return k

    return make("parallel"), make("serial"), calls


def test_picks_the_faster_mode_and_follows_the_load(clock):
    cost = {"parallel": 1.0, "serial": 2.0}  # quiet: parallel twice as fast
    par, ser, calls = _kernels(clock, cost)
    k = AdaptiveKernel(par, ser, max_interval=64)
    for _ in range(300):
        k()
    assert k.current == "parallel"
    quiet = calls[-200:]
    assert quiet.count("serial") <= 4 * k.probe_len  # probes only, the interval having grown

    cost["parallel"] = 15.0  # load arrives: the parallel launch stalls
    calls.clear()
    for _ in range(300):
        k()
    assert k.current == "serial"
    assert calls[:10].count("parallel") <= 3  # noticed within a few steps
    assert calls[-200:].count("parallel") <= 4 * k.probe_len

    cost["parallel"] = 1.0  # load gone: a probe finds parallel faster again
    for _ in range(200):
        k()
    assert k.current == "parallel"


def test_a_bimodal_parallel_mode_under_load_stays_serial(clock):
    """Under load the parallel step is fast (0.6) or stalls for a time slice (8), in short runs (as traced on
    the 2-core machine beside two CPU-bound processes); serial costs 1. A probe with a stall loses, and a
    switch on a lucky all-fast probe that is undone within the interval doubles the interval: the auto mode
    costs at most a few percent more than serial alone."""
    rng = np.random.default_rng(0)
    pattern = iter(np.repeat(rng.random(40_000) < 0.45, rng.integers(1, 6, 40_000)))  # fast runs of 1-5 calls
    calls = []

    def par():
        clock.t += 0.6 if next(pattern) else 8.0
        calls.append("parallel")

    def ser():
        clock.t += 1.0
        calls.append("serial")

    k = AdaptiveKernel(par, ser)
    t0 = clock.t
    n = 20_000
    for _ in range(n):
        k()
    assert (clock.t - t0) / n < 1.10, (clock.t - t0) / n  # serial alone: 1.0; always parallel: ~4.6
    assert calls[-10_000:].count("parallel") < 60
    assert k.current == "serial"


@pytest.mark.parametrize("spike", [3.0, 5.0, 8.0, 50.0])
def test_one_slow_call_of_a_quiet_machine_does_not_switch(clock, spike):
    """A lone hiccup (any size) leaves the mode alone; two of them close together do switch."""
    cost = {"parallel": 0.6, "serial": 1.0}
    par, ser, calls = _kernels(clock, cost)
    k = AdaptiveKernel(par, ser)
    for _ in range(200):
        k()
    assert k.current == "parallel" and k.estimate["serial"] is not None
    switches = k.switches
    cost["parallel"] = spike
    k()
    cost["parallel"] = 0.6
    for _ in range(20):
        k()
    assert k.switches == switches and k.current == "parallel"
    if spike > 1.2 / 0.2:  # big enough that the average stays above the threshold for a few calls
        cost["parallel"] = spike
        k()
        k()
        assert k.current == "serial"


def test_fixed_modes_never_switch(clock):
    cost = {"parallel": 5.0, "serial": 1.0}
    par, ser, calls = _kernels(clock, cost)
    k = AdaptiveKernel(par, ser, mode="parallel")
    for _ in range(50):
        k()
    assert set(calls) == {"parallel"}
    with pytest.raises(ValueError, match="mode must be one of"):
        AdaptiveKernel(par, ser, mode="fast")


def test_environment_variable(monkeypatch):
    monkeypatch.setenv("HYPERLOOP_ENV_PARALLEL", "serial")
    assert _adaptive.default_mode() == "serial"
    monkeypatch.setenv("HYPERLOOP_ENV_PARALLEL", "sometimes")
    with pytest.raises(ValueError, match="HYPERLOOP_ENV_PARALLEL"):
        _adaptive.default_mode()


@pytest.mark.parametrize("env_id", ["hyperloop_env/HyperloopPod-v1", "hyperloop_env/QuarterSuspension-v1"])
def test_every_mode_gives_the_same_trajectories(monkeypatch, env_id):
    import gymnasium as gym

    import hyperloop_env  # noqa: F401

    out = {}
    for mode in ("serial", "parallel", "auto"):
        monkeypatch.setenv("HYPERLOOP_ENV_PARALLEL", mode)
        v = gym.make_vec(env_id, num_envs=16, vectorization_mode="vector_entry_point")
        rng = np.random.default_rng(0)
        obs, _ = v.reset(seed=5)
        rows = [obs]
        for _ in range(120):
            obs, r, te, tr, info = v.step(rng.uniform(-1, 1, v.action_space.shape).astype(np.float32))
            rows += [obs, r[:, None], info["body_acc_m_s2"]]
        kernel = v.unwrapped.core._step_out_fn
        assert kernel.mode == mode
        if mode == "auto":
            assert sum(kernel.calls.values()) == 120
        out[mode] = np.concatenate([np.asarray(x, dtype=np.float64).reshape(16, -1) for x in rows], axis=1)
        v.close()
    np.testing.assert_array_equal(out["serial"], out["parallel"])
    np.testing.assert_array_equal(out["serial"], out["auto"])
