"""The value checks of the hyperparameters: one per key (:data:`CHECKS`), SB3's arguments included.

Each check returns the value (normalised: YAML reads "3e-4" and "1e5" as strings) or
raises :class:`BadValue` with the accepted range; :func:`agents.config.validate_hyperparams`
turns that into a ``ValueError`` naming the file or flag, the key, the range and the
value. Keys without an entry (rarely used SB3 arguments, Python classes) are checked
by building the model on a probe env before a run starts (agents.train).
Re-exported by :mod:`agents.config`.
"""

from __future__ import annotations

import math

from .algorithms import algo_class
from .conditions import resolve_conditions
from .distribution import check_weights


class BadValue(Exception):
    """A value a check refuses; ``expected`` says what the key accepts."""

    def __init__(self, expected: str):
        super().__init__(expected)
        self.expected = expected


def as_number(v):
    """A real number from a number or a numeric string, else None."""
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return v
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return None
    return None


def _int_check(minimum: int, maximum: int | None = None, also=()):
    expected = f"an integer >= {minimum}" + (f" and <= {maximum}" if maximum is not None else "") + \
        "".join(f" or {a}" for a in also)

    def check(v, hp, algo):
        if v in also and not isinstance(v, bool):
            return v
        n = as_number(v)
        if n is None or not math.isfinite(n) or float(n) != int(n):
            raise BadValue(expected)
        n = int(n)
        if n < minimum or (maximum is not None and n > maximum):
            if n in also:
                return n
            raise BadValue(expected)
        return n

    return check


def _float_check(lo: float | None = None, hi: float | None = None, lo_open=False, hi_open=False):
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {hi:g}")
    if lo is not None and hi is not None:
        expected = f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    else:
        expected = "a finite number" + (f" {' and '.join(parts)}" if parts else "")

    def check(v, hp, algo):
        n = as_number(v)
        if n is None or not math.isfinite(n):
            raise BadValue(expected)
        if lo is not None and (n <= lo if lo_open else n < lo):
            raise BadValue(expected)
        if hi is not None and (n >= hi if hi_open else n > hi):
            raise BadValue(expected)
        return float(n) if isinstance(v, str) else v

    return check


def _optional(check, none_text="null"):
    def wrapped(v, hp, algo):
        if v is None:
            return None
        try:
            return check(v, hp, algo)
        except BadValue as e:
            raise BadValue(f"{none_text} or {e.expected}") from None

    return wrapped


def _bool_check(v, hp, algo):
    if not isinstance(v, bool):
        raise BadValue("true or false")
    return v


def _schedule_check(v, hp, algo):
    """A positive number, or 'lin_<positive number>' (linear decay to 0)."""
    expected = "a number > 0 or 'lin_<number > 0>' (linear decay to 0)"
    text = v[4:] if isinstance(v, str) and v.startswith("lin_") else v
    n = as_number(text)
    if n is None or not math.isfinite(n) or n <= 0:
        raise BadValue(expected)
    return v if isinstance(v, str) and v.startswith("lin_") else (float(n) if isinstance(v, str) else v)


def _ent_coef_check(v, hp, algo):
    if algo == "sac":
        expected = "'auto', 'auto_<initial value > 0>' or a number >= 0"
        if isinstance(v, str) and (v == "auto" or v.startswith("auto_")):
            if v != "auto":
                n = as_number(v[5:])
                if n is None or not math.isfinite(n) or n <= 0:
                    raise BadValue(expected)
            return v
    else:
        expected = "a number >= 0"
    try:
        return _float_check(0.0)(v, hp, algo)
    except BadValue:
        raise BadValue(expected) from None


def _target_entropy_check(v, hp, algo):
    if v == "auto":
        return v
    n = as_number(v)
    if n is None or not math.isfinite(n):
        raise BadValue("'auto' or a finite number")
    return float(n) if isinstance(v, str) else v


def _train_freq_check(v, hp, algo):
    expected = "an integer >= 1 (env steps) or [n >= 1, 'step' | 'episode']"
    if isinstance(v, (list, tuple)):
        if len(v) != 2 or v[1] not in ("step", "episode"):
            raise BadValue(expected)
        try:
            n = _int_check(1)(v[0], hp, algo)
        except BadValue:
            raise BadValue(expected) from None
        return [n, v[1]]
    try:
        return _int_check(1)(v, hp, algo)
    except BadValue:
        raise BadValue(expected) from None


def _mapping_check(v, hp, algo):
    if v is not None and not isinstance(v, dict):
        raise BadValue("null or a mapping")
    return v


def _class_check(v, hp, algo):
    if v is not None and not isinstance(v, type):
        raise BadValue("null (a buffer class cannot be given in YAML)")
    return v


def _policy_check(v, hp, algo):
    aliases = sorted(getattr(algo_class(algo), "policy_aliases", {}) or {"MlpPolicy": None})
    if not isinstance(v, str) or v not in aliases:
        raise BadValue(f"one of {', '.join(aliases)}")
    return v


def _seeds_check(v, hp, algo):
    expected = "a count >= 1 (that many seeds from 1_000_000) or a non-empty list of integer seeds >= 0"
    if isinstance(v, int) and not isinstance(v, bool):
        if v < 1:
            raise BadValue(expected)
        return v
    if not (isinstance(v, list) and v and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in v)):
        raise BadValue(expected)
    return v


def _scenarios_check(v, hp, algo):
    from hyperloop_env.envs.core import SCENARIOS

    expected = f"a non-empty list of scenario names ({', '.join(SCENARIOS)})"
    if not (isinstance(v, list) and v and all(isinstance(x, str) and x in SCENARIOS for x in v)):
        raise BadValue(expected)
    return v


def _noise_type_check(v, hp, algo):
    if v not in (None, "normal", "ornstein-uhlenbeck"):
        raise BadValue("null, 'normal' or 'ornstein-uhlenbeck'")
    if v is not None and algo == "ppo":
        raise BadValue("null (action noise applies to SAC and TD3 only, not PPO)")
    return v


def _env_kwargs_check(v, hp, algo):
    if not isinstance(v, dict):
        raise BadValue("a mapping of env arguments")
    return v


def _suite_check(v, hp, algo):
    if not isinstance(v, str) or not v:
        raise BadValue("a suite name such as 'standard' or the path of a suite YAML file")
    return v


def _conditions_check(v, hp, algo):
    if v is None:
        return None
    try:
        return resolve_conditions(v)
    except ValueError:
        raise BadValue("null, 'suite:NAME' (e.g. 'suite:standard') or a list of env-argument mappings") from None


def _condition_weights_check(v, hp, algo):
    """None, a list of numbers >= 0 (one per condition), or with ``conditions: 'suite:NAME'`` a mapping from the
    suite's condition names to numbers (the unnamed ones weigh 1) -> a list in the conditions' order."""
    if v is None:
        return None
    if isinstance(v, dict):
        spec = hp.get("conditions")
        if not (isinstance(spec, str) and spec.startswith("suite:")):
            raise BadValue("a list of numbers >= 0, one per condition (a mapping of names needs conditions: "
                       "'suite:NAME')")
        from hyperloop_env.benchmark.suite import load_suite

        try:
            names = [c.name for c in load_suite(spec[len("suite:"):]).conditions]
        except ValueError:
            raise BadValue(f"a mapping of the condition names of {spec!r} (which does not load)") from None
        unknown = sorted(str(k) for k in v if k not in names)
        if unknown:
            raise BadValue(f"a mapping of condition names of {spec!r} ({', '.join(names)}) to numbers; unknown: "
                       f"{', '.join(unknown)}")
        v = [v.get(n, 1.0) for n in names]
    expected = "null, a list of numbers (finite numbers >= 0, not all 0; one per condition), or a mapping " \
               "condition name -> number"
    if not isinstance(v, (list, tuple)) or not v:
        raise BadValue(expected)
    try:  # the run record's own check of the numbers (the count: agents.config)
        return check_weights(v, len(v))
    except ValueError:
        raise BadValue(expected) from None


def _residual_base_check(v, hp, algo):
    if not isinstance(v, str) or not v:
        raise BadValue("a controller name such as 'lead_pd'")
    return v


def _batch_size_check(v, hp, algo):
    # PPO normalises advantages over a minibatch: SB3 needs at least 2
    return _int_check(2 if algo == "ppo" else 1)(v, hp, algo)


_FRACTION_OPEN_1 = _float_check(0.0, 1.0, lo_open=True)  # (0, 1]

#: key -> check(value, hp, algo) -> normalised value (raises BadValue)
CHECKS = {
    # training keys
    "n_timesteps": _int_check(1),
    "policy": _policy_check,
    "n_envs": _int_check(1),
    "frame_stack": _int_check(1),
    "residual": _bool_check,
    "residual_base": _residual_base_check,
    "residual_scale": _float_check(0.0),
    "residual_penalty": _float_check(0.0),
    "residual_observe_base": _bool_check,
    "residual_paired_reward": _bool_check,
    "env_kwargs": _env_kwargs_check,
    "condition_weights": _condition_weights_check,  # before conditions: a mapping reads the suite's names
    "conditions": _conditions_check,
    "benchmark_suite": _optional(_suite_check),
    "condition_group_size": _int_check(1),
    "eval_freq": _int_check(0),
    "eval_seeds": _seeds_check,
    "eval_scenarios": _scenarios_check,
    "checkpoint_freq": _int_check(0),
    "benchmark_seeds": _seeds_check,
    "benchmark_scenarios": _scenarios_check,
    "noise_type": _noise_type_check,
    "noise_std": _float_check(0.0, lo_open=True),
    # Stable-Baselines3 arguments
    "learning_rate": _schedule_check,
    "batch_size": _batch_size_check,
    "buffer_size": _int_check(1),
    "learning_starts": _int_check(0),
    "gamma": _FRACTION_OPEN_1,
    "tau": _FRACTION_OPEN_1,
    "train_freq": _train_freq_check,
    "gradient_steps": _int_check(1, also=(-1,)),
    "n_steps": _int_check(1),
    "n_epochs": _int_check(1),
    "ent_coef": _ent_coef_check,
    "target_entropy": _target_entropy_check,
    "target_update_interval": _int_check(1),
    "gae_lambda": _float_check(0.0, 1.0),
    "clip_range": _schedule_check,
    "clip_range_vf": _optional(_schedule_check),
    "vf_coef": _float_check(0.0),
    "max_grad_norm": _float_check(0.0, lo_open=True),
    "target_kl": _optional(_float_check(0.0, lo_open=True)),
    "normalize_advantage": _bool_check,
    "use_sde": _bool_check,
    "use_sde_at_warmup": _bool_check,
    "sde_sample_freq": _int_check(-1),
    "stats_window_size": _int_check(1),
    "optimize_memory_usage": _bool_check,
    "policy_delay": _int_check(1),
    "target_policy_noise": _float_check(0.0),
    "target_noise_clip": _float_check(0.0),
    "replay_buffer_class": _class_check,
    "rollout_buffer_class": _class_check,
    "replay_buffer_kwargs": _mapping_check,
    "rollout_buffer_kwargs": _mapping_check,
}
