"""Residual mode: the agent acts on top of a classical controller.

The agent's action ``a`` (in [-1, 1]) is added to the base controller's action
``u_base`` (by default the paper's lead + PD, ``"lead_pd"``)::

    env action = clip(u_base + scale * a, -1, 1)

The base controller runs on the same (raw) observation the env returns and is
reset with the episode, so with ``scale = 0`` the residual env is exactly the base
controller's closed loop, and an untrained agent (a ≈ 0) starts from it.

With ``observe_base=True`` the agent also observes the base's action (appended to
the observation, as in Silver et al. 2018, *Residual policy learning*): the base's
command is a filtered function of the whole observation history (LQG's Kalman
estimate times its gain), which a memoryless network cannot form from one noisy
reading.

* :class:`ResidualWrapper`: a Gymnasium wrapper of one env (training through
  ``DummyVecEnv``).
* :class:`VecResidualWrapper`: the same for an SB3 ``VecEnv`` (the native batched
  vector env), with one batched base controller.
* :class:`ResidualPolicy`: a trained residual agent as a plain controller on the raw
  env (``predict``), so the shared evaluator treats it like any other.
"""

from __future__ import annotations

import copy
import math

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from hyperloop_env import plugins

__all__ = ["ResidualWrapper", "VecResidualWrapper", "ResidualPolicy", "make_base_controller", "reset_controller"]


def make_base_controller(base, env):
    """``base`` as a controller: a controller name registered in :mod:`hyperloop_env.plugins` (the
    baselines), built on ``env``, or an object with ``predict`` (returned as is)."""
    if isinstance(base, str):
        # the controller the benchmark registers under that name (hyperloop_env.plugins): ``lqr`` and ``lqg`` are
        # the tuned ones there, as in every benchmark table (baselines.make_controller alone builds the untuned
        # class defaults, Wk 1.09 instead of 0.75 on nominal roughness)
        try:
            entry = plugins.controller_entry(base)
        except ValueError as e:
            raise ValueError(f"residual base: {e}") from None
        return entry.factory(env)
    if not callable(getattr(base, "predict", None)):
        raise ValueError(f"base must be a controller name or have predict(), got {base!r}")
    return base


def _check_scale(scale) -> float:
    if isinstance(scale, bool) or not isinstance(scale, (int, float, np.floating)) or not math.isfinite(scale) \
            or scale < 0:
        raise ValueError(f"scale must be a finite number >= 0, got {scale!r}")
    return float(scale)


def _combine(base_action, residual_action, scale: float) -> np.ndarray:
    a = np.clip(np.asarray(residual_action, dtype=np.float64), -1.0, 1.0)
    u = np.asarray(base_action, dtype=np.float64).reshape(a.shape)
    return np.clip(u + scale * a, -1.0, 1.0).astype(np.float32)


def _with_base(obs, base_action):
    """The agent's observation with ``observe_base``: the env's observation, then the base's action."""
    obs = np.asarray(obs)
    b = np.asarray(base_action, dtype=obs.dtype if obs.dtype.kind == "f" else np.float32)
    return np.concatenate([obs, b.reshape(obs.shape[:-1] + (-1,))], axis=-1)


def _base_space(space, n_act: int):
    """``space`` (a 1-D Box) widened by ``n_act`` entries in [-1, 1] (the base's action)."""
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"observe_base needs a 1-D Box observation space, got {space!r}")
    low = np.concatenate([space.low, -np.ones(n_act, dtype=space.dtype)])
    high = np.concatenate([space.high, np.ones(n_act, dtype=space.dtype)])
    return gym.spaces.Box(low, high, dtype=space.dtype)


def reset_controller(ctrl):
    """Call ``ctrl.reset()`` if it has one (a filter's state back to rest)."""
    reset = getattr(ctrl, "reset", None)
    if callable(reset):
        reset()


class _BaseOnce:
    """What both residual wrappers share: the base acts on each observation once (its filter advances one
    step per call), at once when the agent sees its action (``observe_base``), else when the agent acts on the
    observation (so never on an episode's last one). Needs ``self.base`` and ``self.observe_base``."""

    _seen = None  # the last observation and its episode-start flag(s)
    _base_action = None  # the base's action on it, once computed

    def _observe(self, obs, start):
        self._seen, self._base_action = (obs, start), None
        if not self.observe_base:
            return obs
        return _with_base(obs, self._base_now())

    def _base_now(self):
        if self._base_action is None:
            obs, start = self._seen
            self._base_action, _ = self.base.predict(obs, episode_start=start, deterministic=True)
        return self._base_action


class ResidualWrapper(_BaseOnce, gym.Wrapper):
    """Env whose action is a residual on a base controller's action.

    Parameters
    ----------
    env : gymnasium.Env
        A hyperloop_env env (``Box(-1, 1)`` actions).
    base : str or controller
        A :func:`baselines.make_controller` name (built on ``env``) or an object with
        SB3's ``predict``. Default ``"lead_pd"``.
    scale : float
        Weight of the agent's action (>= 0). Default 0.5.
    penalty : float
        Reward charged per step for the residual, ``penalty * mean(a²)`` over the action's
        channels (>= 0; default 0): the agent leaves the base controller only where that pays,
        rather than passing its sensor noise on to the actuators.
    observe_base : bool
        Append the base's action (for the observation it is given) to the agent's
        observation. Default False.

    The action space is the env's, the observation space too (widened by the action's
    size with ``observe_base``). ``info`` gains ``"base_action"`` and ``"env_action"``
    (what the env was given).
    """

    def __init__(self, env: gym.Env, base="lead_pd", scale: float = 0.5, penalty: float = 0.0,
                 observe_base: bool = False):
        super().__init__(env)
        self.scale = _check_scale(scale)
        self.penalty = _check_scale(penalty)
        self.observe_base = bool(observe_base)
        self.base = make_base_controller(base, env)
        if self.observe_base:
            self.observation_space = _base_space(env.observation_space, int(np.prod(env.action_space.shape)))

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        reset_controller(self.base)
        return self._observe(obs, True), info

    def step(self, action):
        if self._seen is None:
            raise RuntimeError("call reset() before step()")
        base_action = self._base_now()
        env_action = _combine(base_action, action, self.scale)
        obs, reward, terminated, truncated, info = self.env.step(env_action)
        if self.penalty:
            reward = float(reward) - self.penalty * float(np.mean(np.square(np.clip(action, -1.0, 1.0))))
        info = dict(info, base_action=np.asarray(base_action, dtype=np.float32), env_action=env_action)
        return self._observe(obs, False), reward, terminated, truncated, info


class VecResidualWrapper(_BaseOnce, VecEnvWrapper):
    """:class:`ResidualWrapper` for an SB3 ``VecEnv``: one batched base controller for all envs.

    ``base`` is a controller name (built on ``venv``) or an object whose ``predict``
    takes a batch ``(n_envs, n_obs)`` with per-env ``episode_start``.
    """

    def __init__(self, venv, base="lead_pd", scale: float = 0.5, penalty: float = 0.0, observe_base: bool = False):
        self.observe_base = bool(observe_base)
        obs_space = _base_space(venv.observation_space, int(np.prod(venv.action_space.shape))) if self.observe_base \
            else None
        super().__init__(venv, observation_space=obs_space)
        self.scale = _check_scale(scale)
        self.penalty = _check_scale(penalty)
        self._residual = None
        self.base = make_base_controller(base, venv)

    def _terminal_base_actions(self, obs, infos, done_idx):
        """The base's actions on the final observations of the envs ``done_idx``, from a copy of it (the base itself
        starts their next episodes); the base's actions of the step before if it cannot be copied."""
        batch = np.array(obs, copy=True)
        for i in done_idx:
            batch[i] = infos[i]["terminal_observation"]
        try:
            probe = copy.deepcopy(self.base)
        except Exception:  # noqa: BLE001 - a user's base that does not copy: the step-old action instead
            return self._base_action
        actions, _ = probe.predict(batch, episode_start=np.zeros(self.num_envs, dtype=bool), deterministic=True)
        return np.asarray(actions)

    def reset(self):
        obs = self.venv.reset()
        reset_controller(self.base)
        return self._observe(obs, np.ones(self.num_envs, dtype=bool))

    def step_async(self, actions):
        if self._seen is None:
            raise RuntimeError("call reset() before step()")
        self._residual = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        self.venv.step_async(_combine(self._base_now(), actions, self.scale))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        if self.penalty and self._residual is not None:
            # the residual's own cost: it moves off the base controller only where that pays
            rewards = rewards - np.float32(self.penalty) * np.mean(np.square(self._residual), axis=-1).astype(
                np.float32)
        done_idx = [i for i, info in enumerate(infos) if info.get("terminal_observation") is not None] \
            if self.observe_base else []
        if done_idx:
            # the final observation of an episode (PPO's bootstrap at a time limit) with the base's action on it
            final = self._terminal_base_actions(obs, infos, done_idx)
            for i in done_idx:
                infos[i]["terminal_observation"] = _with_base(infos[i]["terminal_observation"], final[i])
        # SB3 VecEnvs return the reset obs of finished envs: the base starts their new episode on it
        return self._observe(obs, np.asarray(dones, dtype=bool).copy()), rewards, dones, infos


class ResidualPolicy:
    """A residual agent as a controller on the raw env: ``clip(base + scale * model, -1, 1)``.

    Parameters
    ----------
    model
        Anything with SB3's ``predict`` that maps the raw observation to the residual
        action: an SB3 model trained without normalisation, or the
        :class:`agents.policy.TrainedPolicy` that wraps a normalised one.
    base_controller
        The controller the model was trained on (an object with ``predict``, taking
        the same observations in single or batched form).
    scale : float
        The training scale.
    observe_base : bool
        The model was trained with ``observe_base`` (it takes the observation followed by
        the base's action).

    ``predict`` accepts one observation ``(n_obs,)`` or a batch ``(N, n_obs)`` and
    returns float32 actions of the same leading shape and the model's state.
    """

    def __init__(self, model, base_controller, scale: float = 0.5, observe_base: bool = False):
        if not callable(getattr(model, "predict", None)):
            raise ValueError(f"model must have predict(), got {model!r}")
        if not callable(getattr(base_controller, "predict", None)):
            raise ValueError(f"base_controller must have predict(), got {base_controller!r}")
        self.model = model
        self.base = base_controller
        self.scale = _check_scale(scale)
        self.observe_base = bool(observe_base)
        observe = getattr(model, "observe", None) or getattr(base_controller, "observe", None)
        if observe is not None:
            self.observe = observe  # the evaluator builds its env in this observation mode
        overrides = {**dict(getattr(base_controller, "env_overrides", None) or {}),
                     **dict(getattr(model, "env_overrides", None) or {})}
        if overrides:
            self.env_overrides = overrides  # e.g. the guideway preview both read

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        base_action, _ = self.base.predict(observation, episode_start=episode_start, deterministic=True)
        seen = _with_base(observation, base_action) if self.observe_base else observation
        residual, state = self.model.predict(seen, state=state, episode_start=episode_start,
                                             deterministic=deterministic)
        return _combine(base_action, residual, self.scale), state

    def reset(self):
        reset_controller(self.base)
        reset_controller(self.model)

    # where the model was trained (see agents.distribution): the model's, passed through

    @property
    def training_distribution(self):
        return getattr(self.model, "training_distribution", None)

    @property
    def model_path(self):
        return getattr(self.model, "model_path", None)

    def out_of_distribution(self, env_id: str, env_kwargs: dict | None = None) -> list[str]:
        """The model's :meth:`~agents.policy.TrainedPolicy.out_of_distribution` ([] if it has none)."""
        check = getattr(self.model, "out_of_distribution", None)
        return list(check(env_id, env_kwargs)) if callable(check) else []

    def __repr__(self) -> str:
        extra = ", observe_base=True" if self.observe_base else ""
        return f"ResidualPolicy(model={self.model!r}, base={self.base!r}, scale={self.scale}{extra})"
