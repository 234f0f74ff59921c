"""The value checks of the hyperparameters: one per key (:data:`CHECKS`), SB3's arguments included.

Each check returns the value (normalised: YAML reads "3e-4" and "1e5" as strings) or
raises :class:`BadValue` with the accepted range; :func:`agents.config.validate_hyperparams`
turns that into a ``ValueError`` naming the file or flag, the key, the range and the
value. Keys without an entry (rarely used SB3 arguments, Python classes) are checked
by building the model on a probe env before a run starts (agents.train).
Re-exported by :mod:`agents.config`.

Booleans are never numbers here (YAML's ``true`` is not 1). Sizes have ceilings, checked before
anything is allocated (the error names the key, the value and the ceiling); each is far above
what a run of this benchmark uses, and stops a slip of the keyboard (three zeros too many) before
it allocates a buffer, a network or a pool of envs:

=============================  ===============  ========================================================
key                            ceiling          why
=============================  ===============  ========================================================
n_timesteps                    10,000,000,000   ~10 days at 12,500 env-steps/s (the fastest config here)
n_envs, condition_group_size   4,096            each env holds a track and its state; the default is 64
frame_stack                    1,000            the observation grows by this factor
eval_seeds, benchmark_seeds    10,000 seeds     the benchmark's own ceiling: every controller x scenario
                                                x seed is one episode, kept for the report
seeds in those lists           0 .. 2**32 - 1   numpy's and torch's seed range
buffer_size                    10,000,000       SAC/TD3's replay buffer, in transitions
batch_size                     1,000,000        one minibatch on the device
n_steps                        1,000,000        and PPO's rollout buffer n_steps * n_envs <= 10,000,000
n_epochs, gradient_steps       10,000           passes over a rollout / updates per step
policy_kwargs net_arch         64 layers of     a 4,096 x 4,096 layer has 16.8M weights
                               <= 4,096 units
policy_kwargs n_critics        16               SAC/TD3's Q networks
conditions                     1,000            each one is built on a probe env before a run
env_kwargs max_episode_steps   10,000,000       hyperloop_env.envs.limits.MAX_EPISODE_STEPS
=============================  ===============  ========================================================

The command line adds its own: ``--eval-seeds`` as ``eval_seeds`` (:mod:`agents.train.cli`),
``--threads`` <= 1,024, a sweep's ``--seeds`` <= 1,000 training seeds and ``--max-retries`` <= 100
(:mod:`agents.sweep.plan`); a config file has at most 1,000,000 bytes and 100,000 values
(:func:`agents.config.load_yaml`), a literal string 10,000 characters (:mod:`agents.literals`).
"""

from __future__ import annotations

import math
import reprlib

from .algorithms import algo_class
from .conditions import resolve_conditions
from .distribution import check_weights

#: the ceilings (see the table above)
MAX_TIMESTEPS = 10_000_000_000
MAX_ENVS = 4096
MAX_FRAME_STACK = 1000
MAX_EVAL_SEEDS = 10_000
MAX_SEED = 2**32 - 1
MAX_BUFFER_SIZE = 10_000_000
MAX_BATCH_SIZE = 1_000_000
MAX_N_STEPS = 1_000_000
MAX_ROLLOUT = 10_000_000  # n_steps * n_envs
MAX_EPOCHS = 10_000
MAX_LAYERS = 64
MAX_LAYER_WIDTH = 4096
MAX_N_CRITICS = 16
MAX_CONDITIONS = 1000


class BadValue(Exception):
    """A value a check refuses; ``expected`` says what the key accepts. ``key`` and ``value``: a part of the value
    (``env_kwargs``'s ``max_episode_steps``) that is the one refused."""

    def __init__(self, expected: str, key: str | None = None, value=None):
        super().__init__(expected)
        self.expected = expected
        self.key = key
        self.value = value


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 4, 20, 20, 20
_REPR.maxstring, _REPR.maxother, _REPR.maxlong = 200, 200, 60


def show(value) -> str:
    """``repr(value)`` for an error message, shortened (a hostile value may be huge)."""
    return _REPR.repr(value)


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
        if isinstance(v, int) and not isinstance(v, bool) and v in also:
            return v
        n = as_number(v)
        # an int is whole however large (float(10**30) is not exactly 10**30); a float or a string must be
        if n is None or (not isinstance(n, int) and (not math.isfinite(n) or float(n) != int(n))):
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


def _paired_scale_check(v, hp, algo):
    if v != "condition":
        raise BadValue("null or 'condition'")
    return v


def _policy_check(v, hp, algo):
    aliases = sorted(getattr(algo_class(algo), "policy_aliases", {}) or {"MlpPolicy": None})
    if not isinstance(v, str) or v not in aliases:
        raise BadValue(f"one of {', '.join(aliases)}")
    return v


def _seeds_check(v, hp, algo):
    expected = f"a count >= 1 and <= {MAX_EVAL_SEEDS} (that many seeds from 1_000_000) or a non-empty list of at " \
               f"most {MAX_EVAL_SEEDS} integer seeds in [0, {MAX_SEED}]"
    if isinstance(v, int) and not isinstance(v, bool):
        if not 1 <= v <= MAX_EVAL_SEEDS:
            raise BadValue(expected)
        return v
    if not (isinstance(v, list) and 0 < len(v) <= MAX_EVAL_SEEDS
            and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= MAX_SEED for s in v)):
        raise BadValue(expected)
    return v


def _scenarios_check(v, hp, algo):
    from hyperloop_env.envs.core import SCENARIOS

    expected = f"a non-empty list of scenario names ({', '.join(SCENARIOS)})"
    if not (isinstance(v, list) and v and all(isinstance(x, str) and x in SCENARIOS for x in v)):
        raise BadValue(expected)
    return v


def _eval_conditions_check(v, hp, algo):
    """None, or a non-empty list of condition names of the suite ``benchmark_suite`` names (default: standard)."""
    if v is None:
        return None
    from hyperloop_env.benchmark.suite import load_suite

    try:
        suite = load_suite(hp.get("benchmark_suite") or "standard", check_envs=False)
    except ValueError as e:  # the suite named by benchmark_suite (checked on its own) does not load
        raise BadValue(f"condition names of the suite benchmark_suite names, which does not load ({e})") from None
    names = [c.name for c in suite.conditions]
    if not (isinstance(v, list) and v and all(isinstance(x, str) for x in v) and len(set(v)) == len(v)):
        raise BadValue(f"null or a list of distinct condition names of the suite {suite.name!r}")
    bad = [x for x in v if x not in names]
    if bad:
        raise BadValue(f"condition names of the suite {suite.name!r} ({', '.join(names)}); unknown: {', '.join(bad)}")
    return list(v)


def _baselines_check(v, hp, algo):
    from hyperloop_env import plugins

    known = plugins.controller_names()
    if not (isinstance(v, list) and v and all(isinstance(x, str) for x in v) and len(set(v)) == len(v)):
        raise BadValue(f"a non-empty list of distinct controller names ({', '.join(known)})")
    bad = [x for x in v if x not in known]
    if bad:
        raise BadValue(f"controller names ({', '.join(known)}); unknown: {', '.join(bad)}")
    return list(v)


def _noise_type_check(v, hp, algo):
    if v not in (None, "normal", "ornstein-uhlenbeck"):
        raise BadValue("null, 'normal' or 'ornstein-uhlenbeck'")
    if v is not None and algo == "ppo":
        raise BadValue("null (action noise applies to SAC and TD3 only, not PPO)")
    return v


def _env_kwargs_check(v, hp, algo):
    """A mapping (the env checks its own arguments on a probe); ``max_episode_steps``, which gym.make takes for
    its time limit and no env sees, is checked here."""
    from hyperloop_env.envs.limits import MAX_EPISODE_STEPS

    if not isinstance(v, dict):
        raise BadValue("a mapping of env arguments")
    if "max_episode_steps" in v:
        n = v["max_episode_steps"]
        if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_EPISODE_STEPS):
            raise BadValue(f"an integer >= 1 and <= {MAX_EPISODE_STEPS} (the time limit gym.make sets)",
                           key="max_episode_steps", value=n)
    return v


def _suite_check(v, hp, algo):
    if not isinstance(v, str) or not v:
        raise BadValue("a suite name such as 'standard' or the path of a suite YAML file")
    return v


def _conditions_check(v, hp, algo):
    expected = f"null, 'suite:NAME' (e.g. 'suite:standard') or a list of at most {MAX_CONDITIONS} env-argument " \
               f"mappings"
    if v is None:
        return None
    if isinstance(v, (list, tuple)) and len(v) > MAX_CONDITIONS:
        raise BadValue(expected)
    try:
        out = resolve_conditions(v)
    except ValueError:
        raise BadValue(expected) from None
    if len(out) > MAX_CONDITIONS:
        raise BadValue(expected)
    return out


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
    return _int_check(2 if algo == "ppo" else 1, MAX_BATCH_SIZE)(v, hp, algo)


_FRACTION_OPEN_1 = _float_check(0.0, 1.0, lo_open=True)  # (0, 1]

#: key -> check(value, hp, algo) -> normalised value (raises BadValue)
CHECKS = {
    # training keys
    "n_timesteps": _int_check(1, MAX_TIMESTEPS),
    "policy": _policy_check,
    "n_envs": _int_check(1, MAX_ENVS),
    "frame_stack": _int_check(1, MAX_FRAME_STACK),
    "residual": _bool_check,
    "residual_base": _residual_base_check,
    "residual_scale": _float_check(0.0),
    "residual_penalty": _float_check(0.0),
    "residual_observe_base": _bool_check,
    "residual_paired_reward": _bool_check,
    "paired_twin": _optional(_residual_base_check),
    "paired_scale": _optional(_paired_scale_check),
    "env_kwargs": _env_kwargs_check,
    "condition_weights": _condition_weights_check,  # before conditions: a mapping reads the suite's names
    "conditions": _conditions_check,
    "benchmark_suite": _optional(_suite_check),
    "condition_group_size": _int_check(1, MAX_ENVS),
    "eval_freq": _int_check(0),
    "eval_seeds": _seeds_check,
    "eval_scenarios": _scenarios_check,
    "eval_conditions": _eval_conditions_check,
    "checkpoint_freq": _int_check(0),
    "benchmark_seeds": _seeds_check,
    "benchmark_scenarios": _scenarios_check,
    "benchmark_baselines": _baselines_check,
    "noise_type": _noise_type_check,
    "noise_std": _float_check(0.0, lo_open=True),
    # Stable-Baselines3 arguments
    "learning_rate": _schedule_check,
    "batch_size": _batch_size_check,
    "buffer_size": _int_check(1, MAX_BUFFER_SIZE),
    "learning_starts": _int_check(0),
    "gamma": _FRACTION_OPEN_1,
    "tau": _FRACTION_OPEN_1,
    "train_freq": _train_freq_check,
    "gradient_steps": _int_check(1, MAX_EPOCHS, also=(-1,)),
    "n_steps": _int_check(1, MAX_N_STEPS),
    "n_epochs": _int_check(1, MAX_EPOCHS),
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

#: the keys that take true / false (every other key refuses a boolean: YAML's true is not the number 1)
BOOL_KEYS = frozenset(k for k, c in CHECKS.items() if c is _bool_check)

#: the ceilings of the module's table, per key (the largest value a check accepts)
CEILINGS = {
    "n_timesteps": MAX_TIMESTEPS, "n_envs": MAX_ENVS, "condition_group_size": MAX_ENVS,
    "frame_stack": MAX_FRAME_STACK, "eval_seeds": MAX_EVAL_SEEDS, "benchmark_seeds": MAX_EVAL_SEEDS,
    "buffer_size": MAX_BUFFER_SIZE, "batch_size": MAX_BATCH_SIZE, "n_steps": MAX_N_STEPS, "n_epochs": MAX_EPOCHS,
    "gradient_steps": MAX_EPOCHS,
}
