"""Native vector environments: N pods stepped by one batched compiled call.

They share :class:`~hyperloop_env.envs.core.SuspensionCore` with the single envs,
so pod i of ``PodVectorEnv(num_envs=N).reset(seed=s)`` follows exactly the
trajectory of ``PodEnv().reset(seed=s + i)`` under the same actions (as
``SyncVectorEnv`` seeds its sub-envs).

Autoreset follows Gymnasium 1.x, declared in ``metadata["autoreset_mode"]``:
``NEXT_STEP`` (default; the step after an episode ends resets that pod and
returns its first observation with reward 0) or ``SAME_STEP`` (the pod resets in
the same step; its last observation and info are in ``info["final_obs"]`` and
``info["final_info"]``, masked by ``info["_final_obs"]``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .. import physics as ph
from .. import tasks
from .core import SuspensionCore
from .pod import OBS_BOUND, PodEnv, QuarterSuspensionEnv, split_kwargs

_NC = ph.N_CSIG


def build_vector_info(core: SuspensionCore) -> dict:
    """Vector ``info``: the same keys as the single env, each with a leading batch axis."""
    s = core.sig.copy()
    n = core.n_corners
    c = s[:, : n * _NC].reshape(core.batch, n, _NC)
    v = s[:, n * _NC :]
    terms = core.terms.copy()
    return {
        "body_acc_m_s2": c[:, :, ph.S_BODY_ACC],
        "primary_acc_m_s2": c[:, :, ph.S_PRIM_ACC],
        "air_gap_m": c[:, :, ph.S_GAP],
        "track_m": c[:, :, ph.S_TRACK],
        "suspension_travel_m": c[:, :, ph.S_TRAVEL],
        "actuator_force_N": c[:, :, ph.S_ACT],
        "damper_force_N": c[:, :, ph.S_DAMP],
        "actuator_power_W": c[:, :, ph.S_POWER],
        "pitch_rad": v[:, 0],
        "speed_m_s": v[:, 2],
        "position_m": v[:, 3],
        "time_s": core.time_s.copy(),
        "reward_terms": {name: terms[:, k] for k, name in enumerate(tasks.REWARD_TERMS)},
        "termination": np.array([tasks.TERMINATION_REASONS[int(x)] for x in core.status], dtype=object)
        if core.status.any()
        else np.full(core.batch, None, dtype=object),
    }


def _slice_info(info: dict, i: int) -> dict:
    out = {}
    for k, v in info.items():
        out[k] = {kk: float(vv[i]) for kk, vv in v.items()} if isinstance(v, dict) else v[i]
    return out


class _SuspensionVectorEnv(VectorEnv):
    single_env_cls = PodEnv

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, autoreset_mode=AutoresetMode.NEXT_STEP,
                 parallel: bool = True, **kwargs):
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        mode = AutoresetMode(autoreset_mode) if not isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}")
        render_mode = kwargs.pop("render_mode", None)
        if render_mode is not None:
            raise ValueError("the native vector env does not render; use gym.make for a single env")
        n_c = self.single_env_cls.n_corners
        core_kw, task = split_kwargs(kwargs, n_c)
        self.core = SuspensionCore(n_c, int(num_envs), task=task, parallel=parallel, **core_kw)
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps) if max_episode_steps is not None else self.core.max_steps
        self.metadata = {"autoreset_mode": mode, "render_modes": [], "render_fps": int(round(1 / self.core.control_dt_s))}
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.core.n_act,), dtype=np.float32)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(self.core.n_obs,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.control_dt_s = self.core.control_dt_s
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._needs_reset = True

    def reset(self, *, seed=None, options=None):
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None] * self.num_envs if seed is None else [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or a list of {self.num_envs} ints (or None), got {seed!r}")
        first = next((s for s in seeds if s is not None), None)
        super().reset(seed=first)
        for i, s in enumerate(seeds):
            if s is not None:  # None keeps that pod's generator, as SyncVectorEnv does
                self.core.seed(i, s)
        scenario, track = self.core.apply_reset_options(options)
        for i in range(self.num_envs):
            self.core.reset_one(i, scenario=scenario, track=track)
        self._autoreset[:] = False
        self._needs_reset = False
        return self.core.obs.astype(np.float32), build_vector_info(self.core)

    def step(self, actions):
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(actions)
        if a.shape != self.core.actions.shape:
            raise ValueError(f"actions must have shape {self.core.actions.shape}, got {a.shape}")
        if a.dtype.kind not in "fiu" or not np.all(np.isfinite(a)):
            raise ValueError("actions must be finite numbers (NaN or inf found)")
        core = self.core
        core.actions[:] = a
        mode = self.metadata["autoreset_mode"]
        resetting = self._autoreset.copy() if mode == AutoresetMode.NEXT_STEP else None
        if resetting is not None and resetting.any():
            core.actions[resetting] = np.nan  # the kernel leaves these pods alone
            core.step(active=~resetting)
        else:
            core.step()
        obs = core.obs.astype(np.float32)
        rewards = core.reward.copy()
        terminated = core.status > 0
        truncated = (core.elapsed >= self.max_episode_steps) & ~terminated
        info = build_vector_info(core)
        if resetting is not None:
            if resetting.any():
                for i in np.flatnonzero(resetting):
                    core.reset_one(int(i))
                    obs[i] = core.obs[i]
                rewards[resetting] = 0.0
                terminated[resetting] = False
                truncated[resetting] = False
                info = build_vector_info(core)  # the reset pods' info is that of their new episode
            self._autoreset = terminated | truncated
        else:
            done = terminated | truncated
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                final_info = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = obs[i].copy()
                    final_info[i] = _slice_info(info, int(i))
                    core.reset_one(int(i))
                    obs[i] = core.obs[i]
                info["final_obs"], info["_final_obs"] = final_obs, done.copy()
                info["final_info"], info["_final_info"] = final_info, done.copy()
        return obs, rewards, terminated, truncated, info

    def close_extras(self, **kwargs):
        pass


class PodVectorEnv(_SuspensionVectorEnv):
    """N nonlinear 3-DOF pods (see :class:`~hyperloop_env.envs.pod.PodEnv`), batched."""

    single_env_cls = PodEnv


class QuarterSuspensionVectorEnv(_SuspensionVectorEnv):
    """N quarter suspensions (see :class:`~hyperloop_env.envs.pod.QuarterSuspensionEnv`), batched."""

    single_env_cls = QuarterSuspensionEnv
