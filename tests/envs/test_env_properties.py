"""Property-based tests (hypothesis): any env arguments and actions either fail clearly or run finitely.

Every draw of env parameters either raises ``ValueError``/``TypeError`` at construction
(with a message, before any allocation) or runs a short episode whose observations,
rewards and info signals are all finite.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from hyperloop_env.envs import PodEnv, QuarterSuspensionEnv  # noqa: E402
from hyperloop_env.envs.core import SCENARIOS  # noqa: E402

# plausible values plus hostile ones: zero, negative, huge, nan, inf, wrong types
_any_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -1.0, 1e-12, 1e12, float("nan"), float("inf")]),
)
_bad_type = st.sampled_from(["fast", None, [1.0], True])


def _num(good):
    return st.one_of(good, good, good, _any_float, _bad_type)


_ARGUMENTS = st.fixed_dictionaries({}, optional={
    "actuators": st.sampled_from(["physical", "ideal", "magic", {"force_max_N": 1e3}, {"bogus": 1}]),
    "observe": st.sampled_from(["sensors", "state", "everything"]),
    "scenario": st.sampled_from(SCENARIOS + ("nope",)),
    "speed_m_s": _num(st.floats(1.0, 400.0)),
    "episode_s": _num(st.floats(0.05, 0.3)),
    "control_dt_s": _num(st.sampled_from([0.005, 0.0025, 0.01])),
    "substeps": st.one_of(st.integers(1, 8), st.sampled_from([0, -1, 2.5, "4"])),
    "roughness_A_m": _num(st.floats(0.0, 1e-5)),
    "roughness_form": st.sampled_from(["eq17", "eq16", "eq99"]),
    "domain_randomization": _num(st.floats(0.0, 0.3)),
    "sensor_noise": _num(st.floats(0.0, 20.0)),
    "sensor_delay_steps": st.one_of(st.integers(0, 6), st.sampled_from([-1, 1.5])),
    "reward_weighting": st.sampled_from(["none", "wk", "wb?"]),
    "effort_weight": _num(st.floats(0.0, 1.0)),
    "travel_limit_m": _num(st.floats(0.005, 0.1)),
    "min_gap_m": _num(st.floats(0.0, 0.02)),
    "speed_profile": st.one_of(
        st.none(),
        st.just(([0.0, 0.1, 0.3], [150.0, 151.0, 150.5])),
        st.just(([0.0, 0.1], [150.0, -3.0])),
        st.just(lambda t: 150.0 + 2.0 * t),
        st.just(lambda t: float("nan")),
    ),
})


def _finite_step_outputs(obs, reward, info):
    assert np.all(np.isfinite(obs)), obs
    assert math.isfinite(reward), reward
    for key in ("body_acc_m_s2", "air_gap_m", "suspension_travel_m", "actuator_force_N", "damper_force_N"):
        assert np.all(np.isfinite(info[key])), (key, info[key])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kwargs=_ARGUMENTS, pod=st.booleans(), seed=st.integers(0, 2**31 - 1),
       actions=st.lists(st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False, width=32), min_size=4,
                        max_size=4))
def test_construction_fails_clearly_or_episode_is_finite(kwargs, pod, seed, actions):
    cls = PodEnv if pod else QuarterSuspensionEnv
    try:
        env = cls(**kwargs)
    except (ValueError, TypeError) as e:
        assert str(e), "an error must say what was wrong"
        hypothesis.event("refused at construction")
        return
    hypothesis.event("ran an episode")
    obs, info = env.reset(seed=seed)
    assert np.all(np.isfinite(obs))
    a = np.asarray(actions[: env.action_space.shape[0]], dtype=np.float32)
    for _ in range(env.core.max_steps):
        obs, reward, terminated, truncated, info = env.step(a)
        _finite_step_outputs(obs, reward, info)
        if terminated or truncated:
            assert (info["termination"] is not None) == terminated
            break
    env.close()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1),
       actions=st.lists(st.lists(st.floats(-1.0, 1.0, width=32), min_size=4, max_size=4), min_size=20,
                        max_size=20))
def test_any_bounded_action_sequence_keeps_the_pod_finite(seed, actions):
    env = PodEnv(episode_s=0.1, actuators="ideal")
    env.reset(seed=seed)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.asarray(a, dtype=np.float32))
        _finite_step_outputs(obs, reward, info)
        if terminated or truncated:
            break
