"""Hyperparameters: YAML files keyed by env id, as rl-baselines3-zoo keeps them.

``agents/hyperparams/<algo>.yml`` maps each env id to a dict of hyperparameters.
A user file (``train.py --config PATH``) overrides them, either in the same layout
(top-level keys are env ids) or flat (the keys of one env's entry). ``env_kwargs``
is merged key by key; every other key is replaced.

Two kinds of keys are accepted:

* the training keys of :data:`TRAINING_KEYS` (handled by :mod:`agents.train`), and
* the keyword arguments of the algorithm's constructor (``SAC.__init__`` etc.),
  passed through, except the ones the trainer sets itself (:data:`RESERVED_ARGS`).

Anything else raises a ``ValueError`` that names the offending keys.

Zoo conventions kept: ``policy_kwargs`` and ``normalize`` may be Python-literal
strings (``"dict(net_arch=[64, 64])"``, ``"{'norm_obs': True, 'norm_reward': False}"``),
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

__all__ = [
    "ALGOS",
    "TRAINING_KEYS",
    "RESERVED_ARGS",
    "HYPERPARAMS_DIR",
    "algo_class",
    "accepted_keys",
    "load_hyperparams",
    "load_yaml",
    "validate_hyperparams",
    "algo_kwargs",
    "parse_policy_kwargs",
    "normalize_kwargs",
]

ALGOS = ("sac", "ppo", "td3")

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"

#: keys handled by the trainer, with their defaults (documented in agents/hyperparams/*.yml)
TRAINING_KEYS: dict[str, Any] = {
    "n_timesteps": 100_000,  # total environment steps
    "policy": "MlpPolicy",
    "n_envs": 1,  # parallel envs (PPO: native vector env when > 1; SAC/TD3: DummyVecEnv)
    "normalize": False,  # VecNormalize: bool, or a dict / dict-string of VecNormalize kwargs
    "frame_stack": 1,  # VecFrameStack history length (1 = off)
    "residual": False,  # act as a residual on a classical controller (agents.residual)
    "residual_base": "lead_pd",  # the residual's base controller (baselines.make_controller name)
    "residual_scale": 0.5,  # env action = clip(base + scale * agent, -1, 1)
    "env_kwargs": {},  # passed to the env (gym.make); may hold max_episode_steps
    "eval_freq": 10_000,  # env steps between in-training evaluations (0 = off)
    "eval_seeds": 2,  # in-training evaluation: N seeds from 1_000_000, or a list
    "eval_scenarios": ["roughness"],
    "checkpoint_freq": 10_000,  # env steps between checkpoints (0 = off)
    "benchmark_seeds": 5,  # final benchmark: N seeds from 1_000_000, or a list
    "benchmark_scenarios": ["roughness", "bump_5mm", "step_1mm", "white_noise_1mm", "combined_sines"],
    "noise_type": None,  # action noise for SAC/TD3: "normal" or "ornstein-uhlenbeck"
    "noise_std": 0.1,
}

#: constructor arguments the trainer sets itself (rejected in a config)
RESERVED_ARGS = ("self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model",
                 "action_noise")

#: training seeds stay below this; evaluation seeds start here (hyperloop_env.evaluation.EVAL_SEED_BASE)
EVAL_SEED_BASE = 1_000_000


def algo_class(algo: str):
    """The Stable-Baselines3 class of ``algo`` ("sac", "ppo" or "td3")."""
    from stable_baselines3 import PPO, SAC, TD3

    classes = {"sac": SAC, "ppo": PPO, "td3": TD3}
    if algo not in classes:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    return classes[algo]


def _constructor_args(algo: str) -> set[str]:
    params = inspect.signature(algo_class(algo).__init__).parameters
    return {name for name, p in params.items()
            if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)} - set(RESERVED_ARGS)


def accepted_keys(algo: str) -> set[str]:
    """Every key a config for ``algo`` may hold."""
    return set(TRAINING_KEYS) | _constructor_args(algo)


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping; ``ValueError`` (naming the file) if it is not one."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"config file not found: {path}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML: {e}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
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
        raise ValueError(f"{source} has no entry for {env_id!r}; its env ids: {sorted(map(str, data))}")
    entry = data[key]
    if entry is None:
        return {}
    if not isinstance(entry, dict):
        raise ValueError(f"{source}: the entry for {key!r} must be a mapping, got {entry!r}")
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


def load_hyperparams(algo: str, env_id: str, config: str | Path | dict | None = None,
                     overrides: dict | None = None) -> dict:
    """Defaults for (``algo``, ``env_id``), then ``config`` (a path or a dict), then ``overrides``.

    Returns the merged and validated hyperparameters with every training key
    present (defaults filled in). Raises ``ValueError`` naming unknown keys or
    bad values, ``FileNotFoundError`` for a missing config file.
    """
    algo_class(algo)  # validates the name
    default_file = HYPERPARAMS_DIR / f"{algo}.yml"
    defaults = _entry_for(load_yaml(default_file), env_id, str(default_file)) if default_file.exists() else None
    if isinstance(config, (str, Path)):
        user = _entry_for(load_yaml(config), env_id, str(config))
    elif isinstance(config, dict):
        user = _entry_for(config, env_id, "config")
    elif config is None:
        user = None
    else:
        raise ValueError(f"config must be a path, a dict or None, got {type(config).__name__}")
    if defaults is None and user is None:
        raise ValueError(f"no {algo} hyperparameters for {env_id!r} in {default_file}; pass --config with an entry")
    hp = merge(defaults or {}, user or {})
    if overrides:
        hp = merge(hp, overrides)
    return validate_hyperparams(algo, hp)


def _int(hp, key, minimum):
    v = hp[key]
    if isinstance(v, float) and v.is_integer():
        v = int(v)  # YAML reads 1e5 as a float
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise ValueError(f"{key} must be an integer >= {minimum}, got {hp[key]!r}")
    hp[key] = v


def _seeds(hp, key):
    v = hp[key]
    if isinstance(v, int) and not isinstance(v, bool):
        if v < 1:
            raise ValueError(f"{key} must be a count >= 1 or a list of seeds, got {v!r}")
        return
    if not (isinstance(v, list) and v and all(isinstance(s, int) and not isinstance(s, bool) for s in v)):
        raise ValueError(f"{key} must be a count >= 1 or a non-empty list of integer seeds, got {v!r}")


def seed_list(value) -> list[int]:
    """A count N (N seeds from 1_000_000) or a list of seeds, as a list."""
    if isinstance(value, int):
        return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + value))
    return [int(s) for s in value]


def validate_hyperparams(algo: str, hp: dict) -> dict:
    """Check keys and the trainer's values; fill in training defaults. Returns a new dict."""
    accepted = accepted_keys(algo)
    bad = sorted(str(k) for k in hp if k not in accepted)
    if bad:
        hints = {b: difflib.get_close_matches(b, accepted, n=1) for b in bad}
        hint = "; ".join(f"{b!r}: did you mean {m[0]!r}?" for b, m in hints.items() if m)
        raise ValueError(
            f"unknown {algo} hyperparameter(s) {bad}{' (' + hint + ')' if hint else ''}; accepted: training keys "
            f"{sorted(TRAINING_KEYS)} and "
            f"{algo_class(algo).__name__} arguments {sorted(_constructor_args(algo))}"
        )
    hp = {**copy.deepcopy(TRAINING_KEYS), **copy.deepcopy(hp)}
    _int(hp, "n_timesteps", 1)
    _int(hp, "n_envs", 1)
    _int(hp, "frame_stack", 1)
    _int(hp, "eval_freq", 0)
    _int(hp, "checkpoint_freq", 0)
    if not isinstance(hp["residual"], bool):
        raise ValueError(f"residual must be true or false, got {hp['residual']!r}")
    s = hp["residual_scale"]
    if isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s < 0:
        raise ValueError(f"residual_scale must be a finite number >= 0, got {s!r}")
    if not isinstance(hp["residual_base"], str):
        raise ValueError(f"residual_base must be a controller name, got {hp['residual_base']!r}")
    if not isinstance(hp["env_kwargs"], dict):
        raise ValueError(f"env_kwargs must be a mapping, got {hp['env_kwargs']!r}")
    if not isinstance(hp["policy"], str):
        raise ValueError(f"policy must be a policy name such as 'MlpPolicy', got {hp['policy']!r}")
    _seeds(hp, "eval_seeds")
    _seeds(hp, "benchmark_seeds")
    for key in ("eval_scenarios", "benchmark_scenarios"):
        v = hp[key]
        if not (isinstance(v, list) and v and all(isinstance(x, str) for x in v)):
            raise ValueError(f"{key} must be a non-empty list of scenario names, got {v!r}")
    if hp["noise_type"] not in (None, "normal", "ornstein-uhlenbeck"):
        raise ValueError(f"noise_type must be null, 'normal' or 'ornstein-uhlenbeck', got {hp['noise_type']!r}")
    if hp["noise_type"] is not None and algo == "ppo":
        raise ValueError("noise_type (action noise) applies to SAC and TD3 only, not PPO")
    normalize_kwargs(hp)  # parses (raises on a bad value)
    parse_policy_kwargs(hp.get("policy_kwargs"))
    return hp


_LITERAL_NAMESPACE = None


def _eval_literal(text: str, what: str):
    """Evaluate a zoo-style literal (``dict(...)``, ``nn.ReLU``) with no builtins but these names."""
    global _LITERAL_NAMESPACE
    if _LITERAL_NAMESPACE is None:
        import torch

        _LITERAL_NAMESPACE = {"__builtins__": {}, "dict": dict, "list": list, "tuple": tuple, "True": True,
                              "False": False, "None": None, "nn": torch.nn, "th": torch, "torch": torch}
    try:
        return eval(text, dict(_LITERAL_NAMESPACE))  # noqa: S307 - no builtins; config files are the user's own
    except Exception as e:  # noqa: BLE001
        raise ValueError(f"{what}: cannot evaluate {text!r}: {e}") from None


def parse_policy_kwargs(value) -> dict:
    """``policy_kwargs`` as a dict (from a dict, a zoo-style string, or None)."""
    if value is None:
        return {}
    if isinstance(value, str):
        value = _eval_literal(value, "policy_kwargs")
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must be a dict or a string such as 'dict(net_arch=[64, 64])', got {value!r}")
    return value


def normalize_kwargs(hp: dict) -> dict | None:
    """VecNormalize keyword arguments, or None when normalisation is off."""
    v = hp.get("normalize", False)
    if isinstance(v, str):
        v = _eval_literal(v, "normalize")
    if v is False or v is None:
        return None
    kw: dict = {}
    if isinstance(v, dict):
        allowed = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon", "gamma"}
        bad = sorted(set(v) - allowed)
        if bad:
            raise ValueError(f"normalize: unknown VecNormalize argument(s) {bad}; accepted: {sorted(allowed)}")
        kw = dict(v)
    elif v is not True:
        raise ValueError(f"normalize must be true/false or a dict of VecNormalize arguments, got {v!r}")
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
    ctor = _constructor_args(algo)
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
