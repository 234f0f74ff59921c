"""Fuzzing the env arguments from their declaration (issue 25, point 5).

The strategies are built from the fields of :class:`~hyperloop_env.envs.config.PodConfig`
and :class:`~hyperloop_env.envs.config.QuarterConfig` and their type hints (a new field
with a type this file does not know fails at import), plus the vector envs' own
parameters. Each field draws plausible values, the boundaries of its documented range
(the ceilings of :mod:`hyperloop_env.envs.limits`, on either side), and hostile ones:
NaN, ±inf, negative, tiny and huge numbers, booleans, numpy scalars, strings, None and
wrong types. Every drawn value carries a verdict: ``True`` where the declaration refuses
it whatever the other arguments are (a bool for a number, NaN, a size above its ceiling,
a minimum gap at h0, ...), ``False`` where it may be accepted.

Two tests draw from these. One sweeps every edge and hostile value of every argument alone;
the other (hypothesis, derandomized: the same draws on every run) focuses each case on one
argument, drawn from its edges and hostile values, with up to three others drawn anywhere
in their ranges. Every combination must either

* be refused with a ValueError or TypeError whose message names one of the perturbed
  arguments (and be refused whenever a value's verdict says so), or
* be accepted and run ``reset`` and one ``step`` with finite observations and rewards
  (the reward finite in float32 too, as the SB3 adapter hands it out),

in both cases within :data:`TIME_BUDGET_S` and :data:`MEMORY_BUDGET_BYTES` (peak traced by
``tracemalloc``, which counts numpy's buffers). A hang inside the compiled kernel cannot be
interrupted from Python: a ``faulthandler`` watchdog ends the process after
:data:`HANG_S` with every thread's traceback, so CI fails instead of stalling.

The largest accepted sizes (65,536 pods, a 2**24-sample track) are documented limits of
linear cost and are not drawn on their accepted side.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import math
import time
import tracemalloc
import types
import typing
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hyperloop_env.envs import config as cfg
from hyperloop_env.envs import limits
from hyperloop_env.envs.core import MAX_ROUGHNESS_A_M
from hyperloop_env.envs.pod import PodEnv, QuarterSuspensionEnv
from hyperloop_env.envs.vector import PodVectorEnv, QuarterSuspensionVectorEnv
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

#: construction + reset + one step of an example (the usual example takes a few milliseconds)
TIME_BUDGET_S = 2.0
#: peak memory an example may allocate (traced)
MEMORY_BUDGET_BYTES = 256 * 2**20
#: a step that has not returned by then is a hang: the watchdog ends the test process
HANG_S = 120.0

#: examples per argument (about 36 arguments: ~360 examples in all)
EXAMPLES_PER_ARGUMENT = 10
#: arguments perturbed per example (the others keep their defaults, so that many examples are accepted)
MAX_PERTURBED = 4

REFUSE, MAY_RUN = True, False
NAN, INF = float("nan"), float("inf")

KINDS = {  # env class: (config class, vector?)
    PodEnv: (cfg.PodConfig, False),
    QuarterSuspensionEnv: (cfg.QuarterConfig, False),
    PodVectorEnv: (cfg.PodConfig, True),
    QuarterSuspensionVectorEnv: (cfg.QuarterConfig, True),
}

H0 = {cfg.PodConfig: VehicleParams().corner_params.equilibrium_gap_m,
      cfg.QuarterConfig: QuarterParams().equilibrium_gap_m}

# plausible ranges (else default x [1/2, 2], or [0, 0.1] for a zero default)
PLAUSIBLE = {
    "speed_m_s": (40.0, 250.0),
    "control_dt_s": (0.002, 0.006),
    "episode_s": (0.01, 0.2),
    "roughness_A_m": (0.0, 1e-5),
    "domain_randomization": (0.0, 0.3),
    "sensor_noise": (0.0, 10.0),
    "damper_weight": (0.0, 1.0),
    "min_gap_m": (1e-3, 0.02),
    "max_gap_m": (0.05, 0.2),
    "preview_s": (0.0, 0.05),
    "preview_noise_m": (0.0, 1e-3),
    "substeps": (1, 8),
    "sensor_delay_steps": (0, 6),
}


def _up(x):
    return float(np.nextafter(x, INF))


def _down(x):
    return float(np.nextafter(x, 0.0))


def _boundaries(h0):
    """Per field: the documented range's edges, with the verdict on each side."""
    w = limits.MAX_REWARD_WEIGHT
    weight = [(w, MAY_RUN), (w * 1.01, REFUSE), (1e308, REFUSE)]
    return {
        "speed_m_s": [(1e-3, MAY_RUN), (25.0, MAY_RUN), (1e4, MAY_RUN), (1e12, REFUSE), (1e308, REFUSE)],
        "control_dt_s": [(1e-4, MAY_RUN), (0.02, MAY_RUN), (5.0, MAY_RUN), (1e-9, REFUSE), (1e300, REFUSE)],
        "episode_s": [(0.005, MAY_RUN), (0.0025, MAY_RUN), (5e4, MAY_RUN), (1e9, REFUSE)],
        "roughness_A_m": [(0.0, MAY_RUN), (MAX_ROUGHNESS_A_M, MAY_RUN), (_up(MAX_ROUGHNESS_A_M), REFUSE)],
        "domain_randomization": [(0.2, MAY_RUN), (0.999999, MAY_RUN), (1.0, REFUSE)],
        "sensor_noise": [(0.0, MAY_RUN), (limits.MAX_SENSOR_NOISE, MAY_RUN), (_up(limits.MAX_SENSOR_NOISE), REFUSE)],
        "acc_ref_m_s2": [(limits.MIN_ACC_REF_M_S2, MAY_RUN), (_down(limits.MIN_ACC_REF_M_S2), REFUSE),
                         (1e300, MAY_RUN)],
        "effort_weight": weight, "travel_weight": weight, "gap_weight": weight, "damper_weight": weight,
        "termination_penalty": weight,
        "travel_limit_m": [(limits.MIN_TRAVEL_LIMIT_M, MAY_RUN), (_down(limits.MIN_TRAVEL_LIMIT_M), REFUSE),
                           (1e300, MAY_RUN)],
        "min_gap_m": [(h0, REFUSE), (_down(h0), REFUSE), (h0 - limits.MIN_GAP_MARGIN_M, MAY_RUN), (0.05, REFUSE),
                      (0.1, REFUSE), (1e-12, MAY_RUN)],
        "max_gap_m": [(h0, REFUSE), (_up(h0), MAY_RUN), (0.01, REFUSE), (1.0, MAY_RUN), (1e300, MAY_RUN)],
        "max_pitch_rad": [(limits.MAX_PITCH_LIMIT_RAD, MAY_RUN), (_up(limits.MAX_PITCH_LIMIT_RAD), REFUSE),
                          (1e-9, MAY_RUN)],
        "cost_travel_m": [(1e-12, MAY_RUN), (1.0, MAY_RUN)],
        "cost_gap_deviation_m": [(1e-12, MAY_RUN), (1.0, MAY_RUN)],
        "preview_s": [(0.005 * limits.MAX_PREVIEW_STEPS, MAY_RUN), (0.005 * (limits.MAX_PREVIEW_STEPS + 1), MAY_RUN),
                      (0.001, MAY_RUN), (1e308, REFUSE)],
        "preview_noise_m": [(limits.MAX_PREVIEW_NOISE_M, MAY_RUN), (_up(limits.MAX_PREVIEW_NOISE_M), REFUSE)],
        "substeps": [(1, MAY_RUN), (limits.MAX_SUBSTEPS, MAY_RUN), (limits.MAX_SUBSTEPS + 1, REFUSE),
                     (10**9, REFUSE), (0, REFUSE), (2**70, REFUSE)],
        "sensor_delay_steps": [(0, MAY_RUN), (limits.MAX_SENSOR_DELAY_STEPS, MAY_RUN),
                               (limits.MAX_SENSOR_DELAY_STEPS + 1, REFUSE), (10**6, REFUSE), (10**9, REFUSE),
                               (2**70, REFUSE)],
    }


_BOOLS = [(True, REFUSE), (False, REFUSE), (np.True_, REFUSE), (np.False_, REFUSE)]


def _tagged(pairs):
    return st.sampled_from(pairs)


def _float_field(name, default, optional, sequences_too, h0, edge):
    lo, hi = PLAUSIBLE.get(name, (default / 2, default * 2) if default else (0.0, 0.1))
    plausible = st.floats(lo, hi).map(lambda v: (v, MAY_RUN))
    hostile = [(NAN, REFUSE), (INF, REFUSE), (-INF, REFUSE), (-1.0, REFUSE), (-1e-300, REFUSE), (0.0, MAY_RUN),
               (-0.0, MAY_RUN), (5e-324, MAY_RUN), (1e-300, MAY_RUN), (1e300, MAY_RUN),
               (1.7976931348623157e308, MAY_RUN),
               ("1.0", REFUSE), ({}, REFUSE), (object(), REFUSE), *_BOOLS]
    if default is not None:
        hostile += [(np.float64(default), MAY_RUN), (np.float32(default), MAY_RUN)]
        if float(default).is_integer():
            hostile.append((int(default), MAY_RUN))
    if not sequences_too:
        hostile.append(([default if default is not None else 1.0], REFUSE))
    hostile.append((None, MAY_RUN if optional else REFUSE))
    any_float = st.floats(allow_nan=True, allow_infinity=True).map(
        lambda v: (v, REFUSE if not math.isfinite(v) or v < 0 else MAY_RUN))
    edges = _boundaries(h0).get(name, [(default, MAY_RUN)])
    if edge:
        return edges + hostile
    return st.one_of(plausible, plausible, plausible, _tagged(edges), _tagged(hostile), any_float)


def _int_field(name, default, h0, edge):
    lo, hi = PLAUSIBLE[name]
    hostile = [(-1, REFUSE), (-(2**63), REFUSE), (2.5, REFUSE), (float(default), REFUSE), ("4", REFUSE),
               (None, REFUSE), ([default], REFUSE), (np.int64(default), MAY_RUN), (np.int32(default), MAY_RUN),
               *_BOOLS]
    edges = _boundaries(h0)[name]
    if edge:
        return edges + hostile
    return st.one_of(st.integers(lo, hi).map(lambda v: (v, MAY_RUN)), st.integers(lo, hi).map(lambda v: (v, MAY_RUN)),
                     _tagged(edges), _tagged(hostile))


def _literal_field(args, optional, edge):
    good = [(a, MAY_RUN) for a in args]
    bad = [("nope", REFUSE), (1, REFUSE), (["x"], REFUSE), (True, REFUSE)]
    if not optional:
        bad.append((None, REFUSE))
    return good + bad if edge else st.one_of(_tagged(good), _tagged(good), _tagged(bad))


def _speed_profiles(edge):
    def ramp(points):
        times = np.cumsum([0.0] + [dt for dt, _ in points])
        speeds = [150.0] + [150.0 + dv for _, dv in points]
        return (times.tolist(), speeds), MAY_RUN

    drawn = st.lists(st.tuples(st.floats(0.1, 2.0), st.floats(-0.2, 0.2)), min_size=1, max_size=4).map(ramp)
    fixed = [
        (([0.0, 5.0], [150.0, 149.0]), MAY_RUN),
        (([10.0, 11.0], [150.0, 149.9]), MAY_RUN),  # begins after t = 0: 151 m/s at t = 0
        (([0.0, 5.0], [150.0, 160.0]), MAY_RUN),  # 2 m/s²: beyond the pod's limit, fine for a quarter
        (([0.0, 1.0], [1e-3, 1e-3]), MAY_RUN),
        (([4.0, 5.0], [1.0, 1.3]), REFUSE),  # issue 25: -0.2 m/s at t = 0 by extrapolation
        (([1.0, 2.0], [150.0, 300.0]), REFUSE),  # 0 m/s at t = 0
        (([0.0, 1e-310], [150.0, 151.0]), REFUSE),
        (([0.0, 1.0], [150.0, -3.0]), REFUSE),
        (([0.0, 1.0], [150.0, NAN]), REFUSE),
        (([1.0, 0.0], [150.0, 150.0]), REFUSE),
        (([0.0], [150.0]), REFUSE),
        (([0.0, 1.0], [True, True]), REFUSE),
        ((["0", "1"], [150.0, 151.0]), REFUSE),
        (([0.0, 1.0], [150.0, 1e300]), REFUSE),  # the track of 1e300 m/s
        ((np.arange(limits.MAX_SPEED_PROFILE_POINTS + 1.0), np.full(limits.MAX_SPEED_PROFILE_POINTS + 1, 150.0)),
         REFUSE),
        ("fast", REFUSE), (150.0, REFUSE), (([0.0, 1.0],), REFUSE),
    ]
    return fixed if edge else st.one_of(drawn, _tagged(fixed))


_CALLABLES = [
    (lambda t: 150.0 + 0.1 * t, MAY_RUN),
    (lambda t: NAN, REFUSE),
    (lambda t: -1.0, REFUSE),
    (lambda t: True, REFUSE),
    (lambda t: "fast", REFUSE),
    (lambda t: 1e300, REFUSE),
]


def _actuator_dicts(h0, edge):
    fields = [f for f in dataclasses.fields(ActuatorParams) if f.name != "mode"]
    if edge:  # one field at a time
        one = [({f.name: v}, r) for f in fields for v, r in _float_field(f.name, f.default, False, False, h0, True)]
        modes = [({"mode": v}, r) for v, r in _literal_field(("physical", "ideal"), False, True)]
        return one + modes + [({"bogus": 1.0}, REFUSE)]
    numbers = {f.name: _float_field(f.name, f.default, False, False, h0, edge) for f in fields}
    numbers["mode"] = _literal_field(("physical", "ideal"), False, edge)
    numbers["bogus"] = st.just((1.0, REFUSE))

    def tag(d):
        return {k: v for k, (v, _) in d.items()}, any(r for _, r in d.values())

    return st.fixed_dictionaries({}, optional=numbers).map(tag)


def _strategy(name, hint, default, h0, edge=False):
    """The strategy of one field: (value, verdict) pairs from its type hint (``edge``: the list of its range's
    edges and its hostile values instead)."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        members = typing.get_args(hint)
        optional = type(None) in members
        others = [m for m in members if m is not type(None)]
        sequences_too = any(typing.get_origin(m) is Sequence for m in others)
        strategies = [_strategy_member(name, m, default, optional, sequences_too, h0, edge) for m in others]
        if edge:
            return [pair for values in strategies for pair in values] + ([(None, MAY_RUN)] if optional else [])
        if optional:
            strategies.append(st.just((None, MAY_RUN)))
        return st.one_of(*strategies)
    return _strategy_member(name, hint, default, False, False, h0, edge)


def _strategy_member(name, hint, default, optional, sequences_too, h0, edge):
    strategy = _strategy_or_values(name, hint, default, optional, sequences_too, h0, edge)
    if edge and not isinstance(strategy, list):
        raise TypeError(f"test_env_fuzz: no edge values for the field {name}")
    return strategy


def _tagged_or_list(pairs, edge):
    return list(pairs) if edge else _tagged(pairs)


def _strategy_or_values(name, hint, default, optional, sequences_too, h0, edge):
    origin = typing.get_origin(hint)
    if hint is float:
        return _float_field(name, default, optional, sequences_too, h0, edge)
    if hint is int:
        return _int_field(name, default, h0, edge)
    if hint is bool:
        return _tagged_or_list([(True, MAY_RUN), (False, MAY_RUN), (np.True_, MAY_RUN), (1, REFUSE), ("yes", REFUSE),
                                (None, REFUSE)], edge)
    if origin is typing.Literal:
        return _literal_field(typing.get_args(hint), optional, edge)
    if origin in (typing.Union, types.UnionType):
        return _strategy(name, hint, default, h0, edge)
    if hint is ActuatorParams:
        return _tagged_or_list([(ActuatorParams(), MAY_RUN), (ActuatorParams(mode="ideal"), MAY_RUN),
                                (VehicleParams(), REFUSE)], edge)
    if origin is Mapping:
        return _actuator_dicts(h0, edge)
    if hint is VehicleParams:
        return _tagged_or_list([(VehicleParams(), MAY_RUN), (VehicleParams(body_mass_kg=3000.0), MAY_RUN),
                                (QuarterParams(), REFUSE), ("pod", REFUSE)], edge)
    if hint is QuarterParams:
        return _tagged_or_list([(QuarterParams(), MAY_RUN), (VehicleParams(), REFUSE), (1.0, REFUSE)], edge)
    if origin is tuple:  # the speed profile's (times_s, speeds_m_s)
        return _speed_profiles(edge)
    if origin is Callable:
        return _tagged_or_list(_CALLABLES, edge)
    if origin is Sequence:  # sensor_noise: one std per observation
        fixed = [([NAN] * 16, REFUSE), ([-1.0] * 16, REFUSE), ([True] * 16, REFUSE), (["1e-5"] * 16, REFUSE),
                 ([1e7] * 16, REFUSE), ([[1.0], [1.0, 2.0]], REFUSE), (np.zeros(16, dtype=np.float32), MAY_RUN),
                 ([1e-5] * 16, MAY_RUN), ([1e-5] * 7, MAY_RUN), ([1e-5] * 3, MAY_RUN), ([], MAY_RUN)]
        if edge:
            return fixed
        return st.one_of(
            st.integers(0, 17).flatmap(lambda n: st.lists(st.floats(0.0, 1e-2), min_size=n, max_size=n)).map(
                lambda v: (v, MAY_RUN)), _tagged(fixed))
    raise TypeError(f"test_env_fuzz: no strategy for the field {name}: {hint!r} (add one)")


def _field_strategies(config_cls, edge):
    hints = typing.get_type_hints(config_cls)
    return {f.name: _strategy(f.name, hints[f.name], f.default, H0[config_cls], edge)
            for f in dataclasses.fields(config_cls)}


FIELDS = {c: _field_strategies(c, edge=False) for c in (cfg.PodConfig, cfg.QuarterConfig)}
#: per field, the list of its edge and hostile values (swept one by one, and what an example's focus draws)
EDGE_VALUES = {c: _field_strategies(c, edge=True) for c in (cfg.PodConfig, cfg.QuarterConfig)}

VECTOR_VALUES = {
    "num_envs": [(1, MAY_RUN), (3, MAY_RUN), (0, REFUSE), (-1, REFUSE), (2.5, REFUSE), ("2", REFUSE), (None, REFUSE),
                 (np.int64(2), MAY_RUN), (limits.MAX_NUM_ENVS + 1, REFUSE), (10**9, REFUSE), *_BOOLS],
    "max_episode_steps": [(None, MAY_RUN), (1, MAY_RUN), (1000, MAY_RUN), (10**12, MAY_RUN), (0, REFUSE),
                          (-5, REFUSE), (2.5, REFUSE), *_BOOLS],
    "autoreset_mode": [("NextStep", MAY_RUN), ("SameStep", MAY_RUN), ("Disabled", REFUSE), ("later", REFUSE)],
    "parallel": [(True, MAY_RUN), (False, MAY_RUN)],
}
VECTOR_FIELDS = {name: _tagged(values) for name, values in VECTOR_VALUES.items()}


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    """Load every compiled kernel once (numba's cache), outside the examples' time budget."""
    for cls, (_, vector) in KINDS.items():
        for kw in ({}, {"preview_s": 0.01, "reward_weighting": "wk", "observe": "state",
                        "speed_profile": lambda t: 150.0}):
            for own in ({"num_envs": 2}, {"num_envs": 2, "parallel": False, "autoreset_mode": "SameStep"}):
                env = cls(episode_s=0.02, **own, **kw) if vector else cls(episode_s=0.02, **kw)
                env.reset(seed=0)
                env.step(np.zeros(env.action_space.shape, dtype=np.float32))


#: every argument: the config fields of both envs and the vector envs' own (each test case focuses on one)
FOCUS = sorted(set(FIELDS[cfg.PodConfig]) | set(FIELDS[cfg.QuarterConfig]) | set(VECTOR_FIELDS))


def _draw_example(data, focus):
    """An env class and its arguments: the ``focus`` argument at an edge of its range or hostile, and up to
    MAX_PERTURBED - 1 others anywhere in theirs; with every value's verdict."""
    kinds = [k for k, (c, vector) in KINDS.items() if focus in FIELDS[c] or (vector and focus in VECTOR_FIELDS)]
    cls = data.draw(st.sampled_from(kinds), label="env")
    config_cls, vector = KINDS[cls]
    fields = FIELDS[config_cls]
    own = dict(VECTOR_FIELDS) if vector else {}
    others = [n for n in sorted(fields) + sorted(own) if n != focus]
    names = [focus] + data.draw(st.lists(st.sampled_from(others), max_size=MAX_PERTURBED - 1, unique=True),
                                label="other arguments")
    kwargs, vector_kwargs, verdicts = {}, {}, {}
    for name in names:
        if name in own:
            vector_kwargs[name], verdicts[name] = data.draw(own[name], label=name)
        else:
            strategy = _tagged(EDGE_VALUES[config_cls][name]) if name == focus else fields[name]
            kwargs[name], verdicts[name] = data.draw(strategy, label=name)
    if vector and kwargs.get("render_mode") is not None:  # the native vector env does not render
        verdicts["render_mode"] = REFUSE
    return cls, kwargs, vector_kwargs, verdicts


def _construct_and_step(cls, kwargs, vector_kwargs, action_seed):
    """None if the env ran a reset and a step, else the refusal."""
    try:
        env = cls(**vector_kwargs, **kwargs)
    except (ValueError, TypeError) as e:
        return e
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs)), obs
    rng = np.random.default_rng(action_seed)
    obs, reward, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    assert np.all(np.isfinite(obs)), obs
    assert np.all(np.isfinite(reward)) and np.all(np.isfinite(np.float32(reward))), reward
    env.close()
    return None


def _check(cls, kwargs, vector_kwargs, verdicts, action_seed=0):
    """Refused by name (always, where a verdict says so) or a finite reset and step; within the budgets.

    Returns "accepted" or "refused"."""
    perturbed = set(kwargs) | set(vector_kwargs)
    faulthandler.dump_traceback_later(HANG_S, exit=True)
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        refusal = _construct_and_step(cls, kwargs, vector_kwargs, action_seed)
        elapsed = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        faulthandler.cancel_dump_traceback_later()
    must_refuse = sorted(k for k, r in verdicts.items() if r)
    where = f"{cls.__name__}(**{kwargs!r:.300}, **{vector_kwargs})"
    if refusal is None:
        assert not must_refuse, f"{where} accepted {must_refuse}"
    else:
        message = str(refusal)
        assert any(k in message for k in perturbed), \
            f"{where}: the refusal {message!r} names none of {sorted(perturbed)}"
    assert elapsed < TIME_BUDGET_S, f"{where} took {elapsed:.2f} s"
    assert peak < MEMORY_BUDGET_BYTES, f"{where} allocated {peak / 2**20:.0f} MB"
    return "accepted" if refusal is None else "refused"


def _sweep_cases():
    """Every edge and hostile value of every argument, alone: on the single env of its config (alternating
    between the two for the shared fields), the vector envs' own on the vector envs."""
    cases = []
    for name in FOCUS:
        if name in VECTOR_VALUES:
            classes = [PodVectorEnv, QuarterSuspensionVectorEnv]
            values = VECTOR_VALUES[name]
        else:
            classes = [c for c in (PodEnv, QuarterSuspensionEnv) if name in EDGE_VALUES[KINDS[c][0]]]
            values = None
        for k in range(max(len(VECTOR_VALUES.get(name, ())),
                           max((len(EDGE_VALUES[KINDS[c][0]].get(name, ())) for c in classes), default=0))):
            cls = classes[k % len(classes)]
            pairs = values if values is not None else EDGE_VALUES[KINDS[cls][0]][name]
            if k < len(pairs):
                cases.append((cls, name, *pairs[k]))
    return cases


def test_every_edge_and_hostile_value_alone_is_refused_by_name_or_runs_finitely():
    outcomes = {"accepted": 0, "refused": 0}
    for cls, name, value, verdict in _sweep_cases():
        if KINDS[cls][1] and name in VECTOR_VALUES:
            outcome = _check(cls, {}, {name: value}, {name: verdict})
        else:
            outcome = _check(cls, {name: value}, {}, {name: verdict})
        outcomes[outcome] += 1
    assert outcomes["accepted"] > 100 and outcomes["refused"] > 300, outcomes


@pytest.mark.parametrize("focus", FOCUS)
@settings(max_examples=EXAMPLES_PER_ARGUMENT, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data(), action_seed=st.integers(0, 2**32 - 1))
def test_any_declared_argument_is_refused_by_name_or_runs_finitely_within_budget(focus, data, action_seed):
    cls, kwargs, vector_kwargs, verdicts = _draw_example(data, focus)
    outcome = _check(cls, kwargs, vector_kwargs, verdicts, action_seed)
    hypothesis.event(outcome)
