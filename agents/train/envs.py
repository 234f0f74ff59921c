"""The training environment: the env id, its arguments, a probe env and the training VecEnv.

The env id (:func:`resolve_env_id`, :func:`env_short_name`), its arguments (:func:`cli_overrides`,
:func:`complete_env_kwargs`, :func:`parse_env_kwargs`), a probe env that checks them
(:func:`probe_env`) and the training VecEnv (:func:`make_train_env`)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import gymnasium as gym

import hyperloop_env  # noqa: F401  (registers the env ids)

from .. import config as cfg
from ..checks import show
from ..conditions import ConditionMixVecEnv
from ..residual import ResidualWrapper, VecResidualWrapper
from .common import DEFAULT_ENV, CLIError, warn


# --------------------------------------------------------------------------- env


#: the flag that sets each hyperparameter (named in error messages)
OVERRIDE_FLAGS = {"n_timesteps": "--timesteps", "n_envs": "--n-envs", "residual": "--residual",
                  "env_kwargs": "--env-kwargs"}


def cli_overrides(args) -> dict:
    """The hyperparameters that ``--timesteps``, ``--n-envs``, ``--residual`` and ``--env-kwargs`` set
    (shared with agents.sweep); their flags are :data:`OVERRIDE_FLAGS`."""
    overrides = {}
    if args.timesteps:
        overrides["n_timesteps"] = int(args.timesteps)
    if args.n_envs:
        overrides["n_envs"] = int(args.n_envs)
    if args.residual:
        overrides["residual"] = True
    env_kwargs = parse_env_kwargs(getattr(args, "env_kwargs", None))
    if env_kwargs:
        overrides["env_kwargs"] = env_kwargs
    return overrides


def resolve_env_id(env_id: str | None) -> str:
    """A registered env id (``HyperloopPod-v1`` is accepted for ``hyperloop_env/HyperloopPod-v1``)."""
    env_id = env_id or DEFAULT_ENV
    if env_id.startswith("hyperloop_env:"):
        env_id = env_id.split(":", 1)[1]
    if env_id in gym.registry:
        return env_id
    if f"hyperloop_env/{env_id}" in gym.registry:
        return f"hyperloop_env/{env_id}"
    ids = sorted(k for k in gym.registry if k.startswith("hyperloop_env/"))
    raise CLIError(f"unknown env id {env_id!r}; registered hyperloop ids: {', '.join(ids)}")


def env_short_name(env_id: str) -> str:
    """``hyperloop_env/HyperloopPod-v1`` -> ``HyperloopPod``."""
    short = env_id.split("/", 1)[-1]
    return short.rsplit("-v", 1)[0] if "-v" in short else short


def complete_env_kwargs(env_kwargs: dict) -> dict:
    """Add ``max_episode_steps`` when ``episode_s`` is set without it (the time limit must match the track)."""
    kw = dict(env_kwargs)
    if "episode_s" in kw and "max_episode_steps" not in kw:
        episode_s, dt = kw["episode_s"], kw.get("control_dt_s", 0.005)
        # only for numbers the env can take: anything else (a string, a boolean, NaN) is left to the env's own
        # check on the probe, whose message names the argument
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x > 0
               for x in (episode_s, dt)):
            steps = episode_s / dt
            if math.isfinite(steps):
                kw["max_episode_steps"] = max(1, int(round(steps)))
    return kw


def parse_env_kwargs(text: str | None) -> dict:
    """``--env-kwargs``: a JSON object of env arguments ({} for None)."""
    import json

    if text is None:
        return {}
    try:
        value = json.loads(text)
    except RecursionError:
        raise CLIError("--env-kwargs: expected a JSON object such as '{\"episode_s\": 1.0}', got one nested too "
                       "deeply") from None
    except ValueError as e:
        raise CLIError(f"--env-kwargs: expected a JSON object such as '{{\"episode_s\": 1.0}}', got {show(text)} "
                       f"({e})") from None
    if not isinstance(value, dict):
        raise CLIError(f"--env-kwargs: expected a JSON object such as '{{\"episode_s\": 1.0}}', got {show(text)}")
    return value


_GYM_SUFFIX = re.compile(r" was raised from the environment creator for .*$", re.S)


def probe_env(env_id: str, env_kwargs: dict, where: str | None = None):
    """``gym.make(env_id, **env_kwargs)``; a :class:`CLIError` with the env's own message if it refuses them.

    ``where``: the files / flags the env arguments came from, named in the message.
    """
    try:
        return gym.make(env_id, **env_kwargs)
    except (TypeError, ValueError, OverflowError, gym.error.Error) as e:
        msg = _GYM_SUFFIX.sub("", str(e))
        raise CLIError(f"{where + ': ' if where else ''}env_kwargs {show(env_kwargs)} do not fit {env_id}: {msg}") \
            from None


def make_train_env(algo: str, env_id: str, hp: dict, seed: int, vecnormalize_path: str | Path | None = None):
    """The training VecEnv: envs (+ residual) -> VecFrameStack -> VecNormalize, as ``hp`` says.

    PPO with ``n_envs > 1`` steps the native batched vector env
    (:func:`hyperloop_env.envs.sb3.make_sb3_vec_env`); otherwise ``DummyVecEnv``
    over ``n_envs`` single envs, seeded ``seed + i``. ``vecnormalize_path`` restores
    saved statistics (resume).
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecMonitor, VecNormalize

    n_envs = int(hp["n_envs"])
    env_kwargs = dict(hp["env_kwargs"])
    if hp.get("conditions"):
        group = min(int(hp.get("condition_group_size") or 8), n_envs)
        if n_envs % group:
            raise CLIError(f"n_envs ({n_envs}) must be a multiple of condition_group_size ({group})")
        residual = (hp["residual_base"], hp["residual_scale"], hp.get("residual_penalty", 0.0),
                    hp.get("residual_observe_base", False)) if hp["residual"] else None
        try:
            venv = ConditionMixVecEnv(env_id, env_kwargs, hp["conditions"], n_envs=n_envs, group_size=group,
                                      seed=seed, residual=residual, weights=hp.get("condition_weights"),
                                      paired=bool(hp.get("residual_paired_reward")),
                                      twin=None if hp["residual"] else hp.get("paired_twin"),
                                      scale=hp.get("paired_scale"))
        except (TypeError, ValueError) as e:
            raise CLIError(f"conditions: {e}") from None
        venv = VecMonitor(venv)
    elif algo == "ppo" and n_envs > 1:
        from hyperloop_env.envs.sb3 import make_sb3_vec_env

        venv = make_sb3_vec_env(env_id, n_envs=n_envs, seed=seed, **env_kwargs)
        if hp["residual"]:
            venv = VecResidualWrapper(venv, base=hp["residual_base"], scale=hp["residual_scale"],
                                      penalty=hp.get("residual_penalty", 0.0),
                                      observe_base=hp.get("residual_observe_base", False))
        venv = VecMonitor(venv)
    else:
        wrapper, wrapper_kwargs = None, None
        if hp["residual"]:
            wrapper, wrapper_kwargs = ResidualWrapper, {"base": hp["residual_base"], "scale": hp["residual_scale"],
                                                        "penalty": hp.get("residual_penalty", 0.0),
                                                        "observe_base": hp.get("residual_observe_base", False)}
        venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv,
                            wrapper_class=wrapper, wrapper_kwargs=wrapper_kwargs)
    if hp["frame_stack"] > 1:
        # the stack goes inside VecNormalize: off-policy algorithms store VecNormalize's original
        # observations in the replay buffer, which must then be the stacked ones
        venv = VecFrameStack(venv, n_stack=int(hp["frame_stack"]))
    norm = cfg.normalize_kwargs(hp)
    if vecnormalize_path is not None and Path(vecnormalize_path).is_file():
        try:
            venv = VecNormalize.load(str(vecnormalize_path), venv)
        except Exception as e:  # noqa: BLE001
            raise CLIError(f"cannot load {vecnormalize_path}: {type(e).__name__}: {e}") from None
        venv.training = True
    elif norm is not None:
        if vecnormalize_path is not None:
            warn(f"{vecnormalize_path} not found: normalisation statistics start afresh")
        venv = VecNormalize(venv, **norm)
    return venv
