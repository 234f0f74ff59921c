"""Hyperparameters: YAML files keyed by env id, as rl-baselines3-zoo keeps them.

``agents/hyperparams/<algo>.yml`` maps each env id to a dict of hyperparameters.
A user file (``train.py --config PATH``) overrides them, either in the same layout
(top-level keys are env ids) or flat (the keys of one env's entry). ``env_kwargs``
is merged key by key; every other key is replaced.

Two kinds of keys are accepted:

* the training keys of :data:`TRAINING_KEYS` (handled by :mod:`agents.train`), and
* the keyword arguments of the algorithm's constructor (``SAC.__init__`` etc.),
  passed through, except the ones the trainer sets itself (:data:`RESERVED_ARGS`).

Anything else raises a ``ValueError`` that names the offending keys. Every value is checked
for type and range (:data:`CHECKS`: a check per key, SB3's arguments included; booleans are
never numbers; sizes have ceilings, tabled in :mod:`agents.checks`), and the
message names the file or flag the value came from (the ``--config`` path as given, or
``agents/hyperparams/<algo>.yml``), the key, the accepted range and the value. YAML's
numeric strings (``3e-4``, ``1e5``: PyYAML reads them as strings) count as numbers.

Zoo conventions kept: ``policy_kwargs`` and ``normalize`` may be Python-literal
strings (``"dict(net_arch=[64, 64])"``, ``"{'norm_obs': True, 'norm_reward': False}"``), read as
data by :func:`agents.literals.parse_literal` (numbers, strings, lists, ``dict(...)``, torch's
activation modules and optimizers such as ``nn.ReLU``; nothing in a config is evaluated),
``learning_rate`` may be ``"lin_3e-4"`` (linear decay to 0), and TD3/SAC action
noise comes from ``noise_type`` / ``noise_std``. :func:`load_hyperparams` returns
the merged, validated dict in this YAML-serialisable form (what ``config.yml`` of
a run holds); :func:`algo_kwargs` turns it into constructor arguments.
"""

from __future__ import annotations

import copy
import difflib
import inspect
import math
import re
from pathlib import Path
from typing import Any

import yaml

from .algorithms import ALGOS, algo_class  # the algorithms (re-exported)
from .checks import (  # the per-key value checks (re-exported: CHECKS) and their ceilings
    CHECKS, MAX_LAYER_WIDTH, MAX_LAYERS, MAX_N_CRITICS, MAX_ROLLOUT, BadValue, as_number, show)
from .literals import parse_literal  # zoo-style literal strings, read as data

__all__ = [
    "ALGOS",
    "TRAINING_KEYS",
    "RESERVED_ARGS",
    "HYPERPARAMS_DIR",
    "algo_class",
    "accepted_keys",
    "constructor_args",
    "load_hyperparams",
    "load_yaml",
    "validate_hyperparams",
    "algo_kwargs",
    "parse_policy_kwargs",
    "normalize_kwargs",
    "seed_list",
    "default_file_label",
    "load_user_entry",
    "CHECKS",
]

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

#: keys handled by the trainer, with their defaults (documented in agents/hyperparams/*.yml)
TRAINING_KEYS: dict[str, Any] = {
    "n_timesteps": 100_000,  # total environment steps (at most 10_000_000_000)
    "policy": "MlpPolicy",
    "n_envs": 1,  # parallel envs, at most 4096 (PPO: native vector env when > 1; SAC/TD3: DummyVecEnv)
    "normalize": False,  # VecNormalize: bool, or a dict / dict-string of VecNormalize kwargs
    "frame_stack": 1,  # VecFrameStack history length (1 = off; at most 1000)
    "residual": False,  # act as a residual on a classical controller (agents.residual)
    "residual_base": "lead_pd",  # the residual's base controller (baselines.make_controller name)
    "residual_scale": 0.5,  # env action = clip(base + scale * agent, -1, 1)
    "residual_penalty": 0.0,  # training reward - penalty * mean(agent action²) (agents.residual)
    "residual_observe_base": False,  # the agent also observes the base's action (agents.residual)
    # with a residual on conditions: the reward is the pod's minus a twin pod's running the base alone on the
    # same seed (agents.conditions.ConditionMixVecEnv, paired); the default file's true lapses when a config
    # turns the residual or the mixture off
    "residual_paired_reward": False,
    # without a residual, on conditions: the reward is the pod's minus a twin pod's running this controller (e.g.
    # "passive") on the same seed: a control variate that needs no base controller (agents.conditions, twin)
    "paired_twin": None,
    # with a paired reward (residual_paired_reward or paired_twin): "condition" divides it by the twin's running
    # cost per step in its condition, so that every condition weighs the same (agents.conditions, scale)
    "paired_scale": None,
    "env_kwargs": {},  # passed to the env (gym.make); may hold max_episode_steps
    # train on a mixture: "suite:standard" or a list of env-argument dicts over env_kwargs (agents.conditions)
    "conditions": None,
    "condition_group_size": 8,  # pods per group of one condition (n_envs must be a multiple)
    # how often each condition is drawn: null (equally), a list (one number per condition) or, with
    # "suite:NAME", a mapping {condition name: number} (unnamed conditions weigh 1)
    "condition_weights": None,
    "eval_freq": 10_000,  # env steps between in-training evaluations (0 = off)
    "eval_seeds": 2,  # in-training evaluation: N seeds from 1_000_000, or a list (at most 10_000 seeds)
    "eval_scenarios": ["roughness"],
    # in-training evaluation on these conditions of the benchmark suite instead (names; each over env_kwargs, on
    # eval_seeds): every episode's Wk goes to curve.csv, from which the RL protocol draws its learning curves
    "eval_conditions": None,
    "checkpoint_freq": 10_000,  # env steps between checkpoints (0 = off)
    "benchmark_seeds": 5,  # final benchmark: N seeds from 1_000_000, or a list (at most 10_000 seeds)
    "benchmark_suite": None,  # final benchmark on a suite instead ("standard"): the leaderboard in the run directory
    "benchmark_scenarios": ["roughness", "bump_5mm", "step_1mm", "white_noise_1mm", "combined_sines"],
    # the classical controllers beside the agent in the final benchmark (a suite adds its zero and references)
    "benchmark_baselines": ["passive", "lead", "lead_pd", "skyhook", "lqr", "lqg", "preview_lqr", "mpc"],
    "noise_type": None,  # action noise for SAC/TD3: "normal" or "ornstein-uhlenbeck"
    "noise_std": 0.1,
}

#: constructor arguments the trainer sets itself (rejected in a config)
RESERVED_ARGS = ("self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model",
                 "action_noise")

#: training seeds stay below this; evaluation seeds start here (hyperloop_env.metrics.evaluation.EVAL_SEED_BASE)
EVAL_SEED_BASE = 1_000_000


def constructor_args(algo: str) -> set[str]:
    """The keyword arguments of ``algo``'s constructor that a config may set (all but :data:`RESERVED_ARGS`)."""
    params = inspect.signature(algo_class(algo).__init__).parameters
    return {name for name, p in params.items()
            if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)} - set(RESERVED_ARGS)


def accepted_keys(algo: str) -> set[str]:
    """Every key a config for ``algo`` may hold."""
    return set(TRAINING_KEYS) | constructor_args(algo)


#: the largest config file read (the shipped ones have a few kB)
MAX_CONFIG_BYTES = 1_000_000
#: the most values a config may hold, counted through YAML's aliases (which can repeat a value a billion times)
MAX_CONFIG_VALUES = 100_000


def _count_values(data, budget: int) -> int:
    """How many values ``data`` holds (lists and mappings walked, shared ones counted each time), up to ``budget``."""
    stack, n = [data], 0
    while stack and n <= budget:
        v = stack.pop()
        n += 1
        if isinstance(v, dict):
            stack.extend(v.keys())
            stack.extend(v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend(v)
    return n


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping; ``ValueError`` (naming the file) if it is not one, or not a readable file of at most
    :data:`MAX_CONFIG_BYTES` bytes and :data:`MAX_CONFIG_VALUES` values; ``FileNotFoundError`` if it is missing."""
    path = Path(path)
    try:
        if not path.exists():
            raise FileNotFoundError(f"config file not found: {path}")
        if path.is_dir():
            raise ValueError(f"{path}: expected a YAML config file, got a directory")
        if not path.is_file():
            raise ValueError(f"{path}: expected a YAML config file, got a special file (a device, a pipe or a "
                             f"socket)")
        with open(path, "rb") as f:
            raw = f.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError:
        raise
    except OSError as e:
        raise ValueError(f"{path}: cannot read the config file: {e.strerror or e}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ValueError(f"{path}: expected a config file of at most {MAX_CONFIG_BYTES} bytes, got a larger file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file (not UTF-8): expected a YAML config file") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML: {e}") from None
    except RecursionError:
        raise ValueError(f"{path}: not a config file: nested too deeply") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    if _count_values(data, MAX_CONFIG_VALUES) > MAX_CONFIG_VALUES:
        raise ValueError(f"{path}: expected at most {MAX_CONFIG_VALUES} values (aliases counted each time they are "
                         f"used), got more")
    return data


_ENV_ID = re.compile(r"(^|/)[A-Za-z0-9_.]+-v\d+$")


def _is_keyed_by_env(data: dict) -> bool:
    # env ids end in a version ("...-v0"); hyperparameter names never do
    return any(isinstance(k, str) and _ENV_ID.search(k) for k in data)


def _entry_for(data: dict, env_id: str, source: str) -> dict | None:
    if not data:
        return None
    if not _is_keyed_by_env(data):
        return data
    short = env_id.split("/", 1)[-1]
    key = env_id if env_id in data else short if short in data else None
    if key is None:
        raise ValueError(f"{source} has no entry for {env_id!r}; its env ids: {show(sorted(map(str, data)))}")
    entry = data[key]
    if entry is None:
        return {}
    if not isinstance(entry, dict):
        raise ValueError(f"{source}: the entry for {key!r} must be a mapping, got {show(entry)}")
    return entry


def merge(base: dict, override: dict) -> dict:
    """``override`` on top of ``base``; ``env_kwargs`` merged key by key."""
    out = copy.deepcopy(base)
    for k, v in override.items():
        if k == "env_kwargs" and isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = {**out[k], **v}
        else:
            out[k] = copy.deepcopy(v)
    return out


def default_file_label(algo: str) -> str:
    """How an error names the default hyperparameter file of ``algo`` (as the user sees it in the repository)."""
    return f"agents/hyperparams/{algo}.yml"


def _user_entry(env_id: str, config) -> tuple[dict | None, str | None]:
    if isinstance(config, (str, Path)):
        return _entry_for(load_yaml(config), env_id, str(config)), str(config)
    if isinstance(config, dict):
        return _entry_for(config, env_id, "config"), "config"
    if config is None:
        return None, None
    raise ValueError(f"config must be a path, a dict or None, got {type(config).__name__}")


def load_user_entry(env_id: str, config) -> dict:
    """The entry of ``config`` (a path or a dict) for ``env_id``, unvalidated ({} for None)."""
    return _user_entry(env_id, config)[0] or {}


def _sources_of(entry: dict | None, label: str, into: dict):
    for k, v in (entry or {}).items():
        into[k] = label
        if k == "env_kwargs" and isinstance(v, dict):
            for kk in v:
                into[f"env_kwargs.{kk}"] = label


def load_hyperparams(algo: str, env_id: str, config: str | Path | dict | None = None,
                     overrides: dict | None = None, override_sources: dict | str | None = None,
                     return_sources: bool = False):
    """Defaults for (``algo``, ``env_id``), then ``config`` (a path or a dict), then ``overrides``.

    Returns the merged and validated hyperparameters with every training key
    present (defaults filled in); with ``return_sources``, also a dict naming where each
    key came from (``agents/hyperparams/<algo>.yml``, the ``config`` path as given, or
    ``override_sources``: a flag name per key, or one label). Raises ``ValueError`` naming
    the file, the key and the accepted values, ``FileNotFoundError`` for a missing config file.
    """
    algo_class(algo)  # validates the name
    default_file = HYPERPARAMS_DIR / f"{algo}.yml"
    default_label = default_file_label(algo)
    defaults = _entry_for(load_yaml(default_file), env_id, default_label) if default_file.exists() else None
    user, user_label = _user_entry(env_id, config)
    if defaults is None and user is None:
        raise ValueError(f"no {algo} hyperparameters for {env_id!r} in {default_label}; pass --config with an entry")
    sources: dict[str, str] = {}
    _sources_of(defaults, default_label, sources)
    _sources_of(user, user_label, sources)
    hp = merge(defaults or {}, user or {})
    if overrides:
        for k in overrides:
            label = override_sources.get(k, "command line") if isinstance(override_sources, dict) else \
                (override_sources or "command line")
            _sources_of({k: overrides[k]}, label, sources)
        hp = merge(hp, overrides)
    hp = validate_hyperparams(algo, hp, sources)
    return (hp, sources) if return_sources else hp


def seed_list(value) -> list[int]:
    """A count N (N seeds from 1_000_000) or a list of seeds, as a list."""
    if isinstance(value, int):
        return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + value))
    return [int(s) for s in value]


def _where(sources, key: str) -> str:
    if isinstance(sources, str):
        return f"{sources}: "
    if isinstance(sources, dict) and sources.get(key):
        return f"{sources[key]}: "
    return ""


def _fail(sources, key, message):
    raise ValueError(f"{_where(sources, key)}{message}")


def validate_hyperparams(algo: str, hp: dict, sources: dict | str | None = None) -> dict:
    """Check every key and value; fill in training defaults. Returns a new dict.

    ``sources``: where each key came from (a dict key -> file or flag, or one label for
    all), named at the start of the error message. Every error says the key and the
    accepted values.
    """
    if not isinstance(hp, dict):
        raise ValueError(f"{_where(sources, '')}expected a mapping of hyperparameters, got {show(hp)}")
    accepted = accepted_keys(algo)
    bad = sorted(str(k) for k in hp if k not in accepted)
    if bad:
        hints = {b: difflib.get_close_matches(b, accepted, n=1) for b in bad[:5]}
        hint = "; ".join(f"{b!r}: did you mean {m[0]!r}?" for b, m in list(hints.items())[:5] if m)
        _fail(sources, next(k for k in hp if str(k) == bad[0]),
              f"unknown {algo} hyperparameter(s) {show(bad)}{' (' + hint + ')' if hint else ''}; accepted: training "
              f"keys "
              f"{sorted(TRAINING_KEYS)} and "
              f"{algo_class(algo).__name__} arguments {sorted(constructor_args(algo))}")
    hp = {**copy.deepcopy(TRAINING_KEYS), **copy.deepcopy(hp)}
    for key, check in CHECKS.items():
        if key not in hp:
            continue
        try:
            hp[key] = check(hp[key], hp, algo)
        except BadValue as e:
            name = f"{key}.{e.key}" if e.key else key
            _fail(sources, key, f"{name}: expected {e.expected}, got {show(hp[key] if e.key is None else e.value)}")
    try:
        normalize_kwargs(hp)  # parses (raises on a bad value)
    except ValueError as e:
        _fail(sources, "normalize", str(e))
    try:
        _check_policy_kwargs(parse_policy_kwargs(hp.get("policy_kwargs")), algo)
    except ValueError as e:
        _fail(sources, "policy_kwargs", str(e))
    if hp.get("residual_observe_base") and not hp.get("residual"):
        _fail(sources, "residual_observe_base", "residual_observe_base: needs residual: true (the base whose action "
                                                "the agent would observe)")
    if hp.get("paired_twin") is not None and (hp.get("residual") or not hp.get("conditions")):
        _fail(sources, "paired_twin", "paired_twin: needs residual: false and conditions (a residual's twin runs its "
                                      "base: residual_paired_reward)")
    if hp.get("residual_paired_reward") and not (hp.get("residual") and hp.get("conditions")):
        if isinstance(sources, dict) and sources.get("residual_paired_reward") == default_file_label(algo):
            # the default file's pairing is for its own residual mixture: a config that turns the residual or the
            # mixture off has turned it off with them, and is not told about a key it never set
            hp["residual_paired_reward"] = False
        else:
            _fail(sources, "residual_paired_reward", "residual_paired_reward: needs residual: true and conditions "
                                                     "(the twin pods of a condition mixture run the residual's base "
                                                     "alone)")
    if hp.get("paired_scale") is not None and not (hp.get("paired_twin") is not None
                                                   or hp.get("residual_paired_reward")):
        _fail(sources, "paired_scale", "paired_scale: scales a paired reward: needs paired_twin or "
                                       "residual_paired_reward")
    if hp.get("condition_weights") is not None:
        n = len(hp["conditions"]) if hp.get("conditions") else 0
        if not n:
            _fail(sources, "condition_weights", "condition_weights: given without conditions (they weigh the "
                                                "conditions of a mixture)")
        if len(hp["condition_weights"]) != n:
            _fail(sources, "condition_weights", f"condition_weights: expected {n} numbers (one per condition), got "
                                                f"{len(hp['condition_weights'])}")
    # combinations SB3 rejects only once training runs
    if algo == "ppo" and "n_steps" in hp and hp["n_steps"] * hp["n_envs"] < 2:
        _fail(sources, "n_steps", f"n_steps: expected n_steps * n_envs >= 2 (PPO's advantage normalisation), got "
                                  f"n_steps {hp['n_steps']} with n_envs {hp['n_envs']}")
    rollout = int(hp.get("n_steps", 2048)) * hp["n_envs"]  # SB3's default n_steps
    if algo == "ppo" and rollout > MAX_ROLLOUT:
        key = "n_steps" if "n_steps" in hp else "n_envs"
        _fail(sources, key, f"{key}: expected n_steps * n_envs <= {MAX_ROLLOUT} (PPO's rollout buffer holds that "
                            f"many transitions), got n_steps {hp.get('n_steps', 2048)} with n_envs {hp['n_envs']}")
    if algo in ("sac", "td3") and isinstance(hp.get("train_freq"), list) and hp["train_freq"][1] == "episode" \
            and hp["n_envs"] > 1:
        _fail(sources, "train_freq", f"train_freq: expected a number of steps with n_envs {hp['n_envs']} > 1 "
                                     f"(SB3 counts episodes with one env only), got {hp['train_freq']!r}")
    return hp


def _check_policy_kwargs(pk: dict, algo: str):
    """net_arch, activation_fn and n_critics, the policy arguments a typo most often breaks (net sizes bounded by
    :data:`agents.checks.MAX_LAYERS` and :data:`agents.checks.MAX_LAYER_WIDTH` before a network is built); the
    rest at the probe build."""
    import torch

    def layers(v):
        return isinstance(v, (list, tuple)) and len(v) <= MAX_LAYERS and all(
            isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_LAYER_WIDTH for n in v)

    heads = ("pi", "vf") if algo == "ppo" else ("pi", "qf")
    if "net_arch" in pk:
        v = pk["net_arch"]
        ok = layers(v) or (isinstance(v, dict) and v and set(v) <= set(heads) and all(layers(x) for x in v.values()))
        if not ok:
            raise ValueError(f"policy_kwargs: net_arch: expected a list of layer sizes >= 1 and <= {MAX_LAYER_WIDTH} "
                             f"(at most {MAX_LAYERS} layers; e.g. [64, 64]) or dict({'=[...], '.join(heads)}=[...]), "
                             f"got {show(v)}")
    if "activation_fn" in pk:
        v = pk["activation_fn"]
        if not (isinstance(v, type) and issubclass(v, torch.nn.Module)):
            raise ValueError(f"policy_kwargs: activation_fn: expected a torch module class such as nn.ReLU or "
                             f"nn.Tanh, got {show(v)}")
    if "log_std_init" in pk:
        n = as_number(pk["log_std_init"])
        if n is None or not math.isfinite(n):
            raise ValueError(f"policy_kwargs: log_std_init: expected a finite number, got {show(pk['log_std_init'])}")
    if "optimizer_kwargs" in pk:
        ok = pk["optimizer_kwargs"]
        if not isinstance(ok, dict):
            raise ValueError(f"policy_kwargs: optimizer_kwargs: expected a mapping such as dict(eps=1e-5), got "
                             f"{show(ok)}")
        for k in ("eps", "weight_decay", "alpha", "momentum", "lr"):
            n = ok.get(k, 0.0)
            if isinstance(n, bool) or not isinstance(n, (int, float)) or not math.isfinite(n) or n < 0:
                raise ValueError(f"policy_kwargs: optimizer_kwargs: {k}: expected a finite number >= 0, got "
                                 f"{show(ok[k])}")
    if "n_critics" in pk:
        n = pk["n_critics"]
        if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_N_CRITICS):
            raise ValueError(f"policy_kwargs: n_critics: expected an integer >= 1 and <= {MAX_N_CRITICS}, got "
                             f"{show(n)}")


def parse_policy_kwargs(value) -> dict:
    """``policy_kwargs`` as a dict (from a dict, a zoo-style string, or None)."""
    if value is None:
        return {}
    if isinstance(value, str):
        value = parse_literal(value, "policy_kwargs")
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ValueError(f"policy_kwargs must be a dict (of argument names) or a string such as "
                         f"'dict(net_arch=[64, 64])', got {show(value)}")
    return value


def normalize_kwargs(hp: dict) -> dict | None:
    """VecNormalize keyword arguments, or None when normalisation is off."""
    v = hp.get("normalize", False)
    if isinstance(v, str):
        v = parse_literal(v, "normalize")
    if v is False or v is None:
        return None
    kw: dict = {}
    if isinstance(v, dict):
        allowed = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon", "gamma"}
        bad = sorted(map(str, set(v) - allowed))
        if bad:
            raise ValueError(f"normalize: unknown VecNormalize argument(s) {bad}; accepted: {sorted(allowed)}")
        kw = dict(v)
        for key in ("norm_obs", "norm_reward"):
            if key in kw and not isinstance(kw[key], bool):
                raise ValueError(f"normalize: {key}: expected true or false, got {show(kw[key])}")
        for key in ("clip_obs", "clip_reward", "epsilon"):
            n = as_number(kw.get(key, 1.0))
            if n is None or not math.isfinite(n) or n <= 0 or isinstance(kw.get(key), str):
                raise ValueError(f"normalize: {key}: expected a number > 0, got {show(kw[key])}")
        if "gamma" in kw:
            n = as_number(kw["gamma"])
            if n is None or isinstance(kw["gamma"], str) or not 0 < n <= 1:
                raise ValueError(f"normalize: gamma: expected a number in (0, 1], got {show(kw['gamma'])}")
    elif v is not True:
        raise ValueError(f"normalize must be true/false or a dict of VecNormalize arguments, got {show(v)}")
    kw.setdefault("gamma", hp.get("gamma", 0.99))
    return kw


def _schedule(value, key):
    if isinstance(value, str):
        if value.startswith("lin_"):
            try:
                start = float(value[4:])
            except ValueError:
                raise ValueError(f"{key}: expected 'lin_<number>', got {value!r}") from None

            def linear(progress_remaining: float, start=start) -> float:
                return progress_remaining * start

            return linear
        try:
            return float(value)
        except ValueError:
            raise ValueError(f"{key}: expected a number or 'lin_<number>', got {value!r}") from None
    return value


def algo_kwargs(algo: str, hp: dict, n_actions: int | None = None) -> dict:
    """Constructor keyword arguments for ``algo_class(algo)`` from validated hyperparameters."""
    ctor = constructor_args(algo)
    kw = {k: copy.deepcopy(v) for k, v in hp.items() if k in ctor and k not in TRAINING_KEYS}
    if "policy_kwargs" in kw:
        kw["policy_kwargs"] = parse_policy_kwargs(kw["policy_kwargs"])
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in kw:
            kw[key] = _schedule(kw[key], key)
    if isinstance(kw.get("train_freq"), list):
        kw["train_freq"] = tuple(kw["train_freq"])  # zoo: [1, "episode"]
    if hp.get("noise_type") is not None:
        if n_actions is None:
            raise ValueError("noise_type needs the number of actions")
        import numpy as np
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        cls = NormalActionNoise if hp["noise_type"] == "normal" else OrnsteinUhlenbeckActionNoise
        kw["action_noise"] = cls(mean=np.zeros(n_actions), sigma=float(hp["noise_std"]) * np.ones(n_actions))
    return kw
