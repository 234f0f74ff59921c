"""The latency of one control step at batch 1 on one CPU thread, against the env's control step.

:func:`onnx_latency` times ``InferenceSession.run`` of an exported graph (intra- and inter-op
threads 1, sequential execution), :func:`python_latency` the Python controller's ``predict``
(torch and the numerical libraries on one thread; MPC's ``predict`` includes its OSQP solves, whose
own times it reports as well). Both run closed loop on the nominal env (the observations a pod
would see, seeds from 3,000,000), after ``warmup`` untimed steps, with ``time.perf_counter_ns``
(wall clock) and ``time.thread_time_ns`` (the calling thread's CPU time: what the step costs one
core, without the time other processes took the core away; onnxruntime with one thread runs its
kernels on the calling thread) around the call alone.
"""

from __future__ import annotations

import dataclasses
import os
import time

import gymnasium as gym
import numpy as np

__all__ = ["LatencyResult", "onnx_latency", "python_latency", "format_table", "TARGET_P99_MS"]

#: the target for a shipped learned policy's exported step, p99 [ms]
TARGET_P99_MS = 0.5


@dataclasses.dataclass(frozen=True)
class LatencyResult:
    """Percentiles [ms] of one control step's wall-clock time."""

    target: str
    runtime: str
    steps: int
    p50_ms: float
    p99_ms: float
    max_ms: float
    control_dt_ms: float
    cpu_p50_ms: float = float("nan")
    cpu_p99_ms: float = float("nan")
    cpu_max_ms: float = float("nan")
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def p99_fraction_of_step(self) -> float:
        return self.p99_ms / self.control_dt_ms


def _percentiles(ns) -> tuple[float, float, float]:
    a = np.asarray(ns, dtype=float) / 1e6
    return float(np.percentile(a, 50)), float(np.percentile(a, 99)), float(a.max())


def _one_thread():
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)


def _closed_loop(env_id, env_kwargs, act, steps, warmup, seed0=3_000_000):
    """Run ``act(obs, start) -> (action, (wall ns, cpu ns))`` closed loop for warmup + steps steps; the timings."""
    env = gym.make(env_id, **env_kwargs)
    times = []
    try:
        seed = seed0
        obs, _ = env.reset(seed=seed)
        start = True
        for k in range(warmup + steps):
            a, ns = act(obs, start)
            if k >= warmup:
                times.append(ns)
            obs, _, term, trunc, _ = env.step(a)
            start = False
            if term or trunc:
                seed += 1
                obs, _ = env.reset(seed=seed)
                start = True
    finally:
        env.close()
    return times


def onnx_latency(path, env_kwargs: dict | None = None, steps: int = 2000, warmup: int = 200, threads: int = 1):
    """:class:`LatencyResult` of ``InferenceSession.run`` of the exported graph at ``path``, batch 1."""
    from .onnx_policy import OnnxPolicy

    _one_thread()
    pol = OnnxPolicy(path, threads=threads)
    kw = dict(env_kwargs or pol.export_env_kwargs)
    kw["observe"] = pol.observe
    kw.update(pol.env_overrides)
    sess = pol.session
    state = np.zeros((1, pol.n_state), dtype=np.float32)

    def act(obs, start):
        nonlocal state
        if start:
            state = np.zeros_like(state)
        feed = {"obs": np.asarray(obs, dtype=np.float32).reshape(1, -1), "state": state}
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        a, state = sess.run(None, feed)
        t1, c1 = time.perf_counter_ns(), time.thread_time_ns()
        return a[0], (t1 - t0, c1 - c0)

    times = _closed_loop(pol.env_id, kw, act, steps, warmup)
    return _result(str(path), f"onnxruntime ({threads} thread)", times, pol.control_dt_s * 1e3, {})


def python_latency(source, env_id: str, env_kwargs: dict | None = None, steps: int = 2000, warmup: int = 200,
                   options: dict | None = None):
    """:class:`LatencyResult` of the Python ``predict`` of a model zip or a registered controller, batch 1.

    For a controller with ``solve_times_s`` (MPC) ``extra`` holds its QPs' p50/p99/max [ms] over the
    same steps.
    """
    from hyperloop_env.benchmark.engine import make_baseline

    from ..policy import load_policy
    from .parity import is_model_path

    _one_thread()
    env_kwargs = dict(env_kwargs or {})
    if is_model_path(source):
        pol = load_policy(source, env_id=env_id, env_kwargs=env_kwargs)
    elif options:
        from hyperloop_env import plugins

        entry = plugins.controller_entry(source)
        kw = dict(env_kwargs, **({"observe": entry.observe} if entry.observe else {}), **dict(entry.env_overrides))
        probe = gym.make(env_id, **kw)
        try:
            pol = entry.factory(probe, **options)
        finally:
            probe.close()
    else:
        pol = make_baseline(source, env_id, env_kwargs)
    kw = dict(env_kwargs)
    if getattr(pol, "observe", None):
        kw["observe"] = pol.observe
    kw.update(getattr(pol, "env_overrides", None) or {})
    dt_ms = None

    def act(obs, start):
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        a, _ = pol.predict(obs, episode_start=start, deterministic=True)
        t1, c1 = time.perf_counter_ns(), time.thread_time_ns()
        return a, (t1 - t0, c1 - c0)

    solve = getattr(pol, "solve_times_s", None)
    n_before = len(solve) if isinstance(solve, list) else 0
    times = _closed_loop(env_id, kw, act, steps, warmup)
    probe = gym.make(env_id, **kw)
    try:
        from baselines.base import env_spec

        dt_ms = env_spec(probe).control_dt_s * 1e3
    finally:
        probe.close()
    extra = {}
    solve = getattr(pol, "solve_times_s", None)
    if solve is not None and len(solve) > n_before:
        s = np.asarray(list(solve)[n_before:], dtype=float)[-steps:] * 1e9
        p50, p99, mx = _percentiles(s)
        extra = {"qp_p50_ms": p50, "qp_p99_ms": p99, "qp_max_ms": mx}
    return _result(str(source), "python (1 thread)", times, dt_ms, extra)


def _result(target, runtime, times, dt_ms, extra) -> LatencyResult:
    wall = _percentiles([t[0] for t in times])
    cpu = _percentiles([t[1] for t in times])
    return LatencyResult(target, runtime, len(times), *wall, control_dt_ms=dt_ms, cpu_p50_ms=cpu[0],
                         cpu_p99_ms=cpu[1], cpu_max_ms=cpu[2], extra=extra)


def format_table(results) -> str:
    """A Markdown table of :class:`LatencyResult` rows."""
    lines = [("| controller | runtime | steps | p50 [ms] | p99 [ms] | max [ms] | p99 / control step | CPU p50 / p99 / "
              "max [ms] | notes |"),
             "|---|---|---:|---:|---:|---:|---:|---|---|"]
    for r in results:
        notes = ", ".join(f"{k.replace('_ms', '')} {v:.3f} ms" for k, v in r.extra.items())
        lines.append(f"| {r.target} | {r.runtime} | {r.steps} | {r.p50_ms:.3f} | {r.p99_ms:.3f} | {r.max_ms:.3f} | "
                     f"{100 * r.p99_fraction_of_step:.1f} % of {r.control_dt_ms:g} ms | {r.cpu_p50_ms:.3f} / "
                     f"{r.cpu_p99_ms:.3f} / {r.cpu_max_ms:.3f} | {notes} |")
    return "\n".join(lines)
