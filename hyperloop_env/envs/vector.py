"""Native vector environments: N pods stepped by one batched compiled call.

They share :class:`~hyperloop_env.envs.core.SuspensionCore` with the single envs,
so pod i of ``PodVectorEnv(num_envs=N).reset(seed=s)`` follows exactly the
trajectory of ``PodEnv().reset(seed=s + i)`` under the same actions (as
``SyncVectorEnv`` seeds its sub-envs).

Autoreset follows Gymnasium 1.x, declared in ``metadata["autoreset_mode"]``:
``NEXT_STEP`` (default; the step after an episode ends resets that pod and
returns its first observation and info with reward 0) or ``SAME_STEP`` (the pod
resets in the same step, as in SyncVectorEnv: its last observation and info are in
``info["final_obs"]`` and ``info["final_info"]``, masked by ``info["_final_obs"]``;
the returned observation and the top-level info entries are its new episode's, the
reward and flags those of the step that ended it).

Each step returns arrays of its own (observations float32, rewards, flags), and the
info arrays are views of one block allocated for that step, so nothing a step
returned changes later.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hyperloop_env.envs import tasks
from hyperloop_env.envs.config import (
    Actuators,
    EnvConfig,
    PodConfig,
    QuarterConfig,
    Scenario,
    SensorNoise,
    SpeedProfile,
)
from hyperloop_env.envs.core import SuspensionCore
from hyperloop_env.envs.limits import is_integer
from hyperloop_env.envs.pod import INFO_GATHER, INFO_NAMES, OBS_BOUND, PodEnv, QuarterSuspensionEnv
from hyperloop_env.model.params import QuarterParams, VehicleParams

#: the vector env's own parameters, before the env arguments
VECTOR_ARGS = ("num_envs", "max_episode_steps", "autoreset_mode", "parallel")


def _fresh_outputs(core: SuspensionCore):
    """Fresh (out, obs, terminated, truncated) arrays for one step of all pods (see :func:`_gather`)."""
    B = core.batch
    return (np.empty((B, tasks.N_OUT_FIXED + INFO_GATHER[core.n_corners].size)),
            np.empty((B, core.n_obs_env), np.float32), np.empty(B, dtype=bool), np.empty(B, dtype=bool))


def _advance_gather(core: SuspensionCore, max_steps: int):
    """One control step of all pods and its outputs as fresh arrays, in one compiled pass (see :func:`_gather`)."""
    into = _fresh_outputs(core)
    core.advance_gather(INFO_GATHER[core.n_corners], max_steps, *into)
    core.update_speed_reference()
    core.fill_preview(into[1])
    return into


def _gather(core: SuspensionCore, max_steps: int, into=None, idx=None):
    """The step's outputs of the pods ``idx`` (default all) as fresh arrays: (out, obs, terminated, truncated).

    ``out`` columns as in :func:`tasks.gather_outputs` (reward, terms, time, then the info signals
    in the order of ``pod.INFO_GATHER``), ``obs`` float32 (B, n_obs). With ``into=(out, obs,
    terminated, truncated)`` the pods ``idx`` are written into those arrays.
    """
    if into is None:
        into = _fresh_outputs(core)
    idx = core._arange if idx is None else idx
    tasks.gather_outputs(core.fb, core.layout, INFO_GATHER[core.n_corners], max_steps, idx, *into)
    core.fill_preview(into[1], idx)
    return into


def _info(core: SuspensionCore, out: np.ndarray, terminated: np.ndarray) -> dict:
    """``info`` as views of the step's fresh output block (nothing is copied; nothing later overwrites it)."""
    n = core.n_corners
    o = tasks.N_OUT_FIXED
    info = {name: out[:, o + k * n : o + (k + 1) * n] for k, name in enumerate(INFO_NAMES)}
    m = o + len(INFO_NAMES) * n
    info["pitch_rad"] = out[:, m]
    info["speed_m_s"] = out[:, m + 1]
    info["position_m"] = out[:, m + 2]
    info["time_s"] = out[:, tasks.O_TIME]
    info["reward_terms"] = {name: out[:, tasks.O_TERMS + k] for k, name in enumerate(tasks.REWARD_TERMS)}
    info["cost"] = out[:, tasks.O_COST]
    term = np.full(core.batch, None, dtype=object)
    if terminated.any():
        for i in np.flatnonzero(terminated):
            term[i] = tasks.TERMINATION_REASONS[int(core.status[i])]
    info["termination"] = term
    return info


def _slice_info(info: dict, i: int) -> dict:
    """Pod ``i``'s entries of a vector ``info``, as the single env gives them (copies)."""
    out = {}
    for k, v in info.items():
        if isinstance(v, dict):
            out[k] = {kk: float(vv[i]) for kk, vv in v.items()}
        elif isinstance(v, np.ndarray) and v.ndim > 1:
            out[k] = v[i].copy()
        else:
            out[k] = v[i]
    return out


class _SuspensionVectorEnv(VectorEnv):
    single_env_cls = PodEnv

    def __init__(self, config: EnvConfig, num_envs: int = 1, max_episode_steps: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, parallel: bool = True):
        if not isinstance(config, self.single_env_cls.config_cls):
            raise TypeError(f"{type(self).__name__} takes a {self.single_env_cls.config_cls.__name__}, got {config!r}")
        if not (is_integer(num_envs) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if not (max_episode_steps is None or (is_integer(max_episode_steps) and max_episode_steps >= 1)):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}")
        try:
            mode = AutoresetMode(autoreset_mode) if not isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        except ValueError:
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}") from None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {autoreset_mode!r}")
        if config.render_mode is not None:
            raise ValueError(f"render_mode must be None (got {config.render_mode!r}): the native vector env does not "
                             "render; use gym.make for a single env")
        self.config = config
        self.core = SuspensionCore(self.single_env_cls.n_corners, int(num_envs), parallel=parallel,
                                   **config.core_kwargs())
        self.num_envs = int(num_envs)
        self.max_episode_steps = self.core.episode_steps(max_episode_steps)  # as the single env (episode_s caps it)
        self.metadata = {"autoreset_mode": mode, "render_modes": [], "render_fps": int(round(1 / self.core.control_dt_s))}
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(self.core.n_act,), dtype=np.float32)
        self.single_observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(self.core.n_obs_env,),
                                                   dtype=np.float32)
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
        out, obs, terminated, _ = _gather(self.core, self.max_episode_steps)
        return obs, _info(self.core, out, terminated)

    def step(self, actions):
        if self._needs_reset:
            raise RuntimeError("call reset() before step(): the env has no episode yet")
        a = np.asarray(actions)
        if a.shape != self.core.actions.shape:
            raise ValueError(f"actions must have shape {self.core.actions.shape}, got {a.shape}")
        if a.dtype.kind not in "fiu" or not np.all(np.isfinite(a)):
            raise ValueError("actions must be finite numbers (NaN or inf found)")
        core = self.core
        core.actions[:] = a
        next_step = self.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        resetting = self._autoreset if next_step and self._autoreset.any() else None
        if resetting is not None:
            core.actions[resetting] = np.nan  # the kernel leaves these pods alone
        out, obs, terminated, truncated = _advance_gather(core, self.max_episode_steps)
        rewards = out[:, tasks.O_REWARD].copy()  # a contiguous array of its own
        if next_step:
            if resetting is not None:
                idx = np.flatnonzero(resetting)
                for i in idx:
                    core.reset_one(int(i))
                # the reset pods' outputs are those of their new episode: first observation, reward 0, not done
                _gather(core, self.max_episode_steps, into=(out, obs, terminated, truncated), idx=idx)
                rewards[idx] = 0.0
                terminated[idx] = False
                truncated[idx] = False
            info = _info(core, out, terminated)
            self._autoreset = terminated | truncated
        else:
            info = _info(core, out, terminated)
            done = terminated | truncated
            if done.any():
                idx = np.flatnonzero(done)
                final_obs = np.full(self.num_envs, None, dtype=object)
                final_info = np.full(self.num_envs, None, dtype=object)
                for i in idx:
                    final_obs[i] = obs[i].copy()
                    final_info[i] = _slice_info(info, int(i))
                    core.reset_one(int(i))
                # as SyncVectorEnv: the reset pods' observation and info are those of their new episode;
                # reward, terminated and truncated stay those of the step that ended it
                scratch = (np.empty(self.num_envs, dtype=bool), np.empty(self.num_envs, dtype=bool))
                _gather(core, self.max_episode_steps, into=(out, obs, *scratch), idx=idx)
                info["termination"][idx] = None
                info["final_obs"], info["_final_obs"] = final_obs, done.copy()
                info["final_info"], info["_final_info"] = final_info, done.copy()
        return obs, rewards, terminated, truncated, info

    def close_extras(self, **kwargs):
        pass


class PodVectorEnv(_SuspensionVectorEnv):
    """N nonlinear 3-DOF pods (see :class:`~hyperloop_env.envs.pod.PodEnv`), batched.

    Parameters
    ----------
    num_envs : int
        Number of pods N, at most 65,536 (``limits.MAX_NUM_ENVS``; with the state rows within 2 GiB and the
        tracks within 2 GiB in all).
    max_episode_steps : int or None
        Time limit (``gym.make_vec`` passes the registered 1000); ``episode_s`` caps it.
    autoreset_mode : AutoresetMode
        ``NEXT_STEP`` (default) or ``SAME_STEP`` (see the module docstring).
    parallel : bool
        Allow the multi-threaded compiled kernel (False: always serial).
    actuators, observe, ... :
        Keyword-only: the single env's arguments, the fields of
        :class:`~hyperloop_env.envs.config.PodConfig` (``render_mode`` must be None: no rendering).
    """

    single_env_cls = PodEnv

    # PodConfig's fields after the vector env's own parameters (tests/envs/test_env_config.py keeps them equal)
    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        parallel: bool = True,
        *,
        actuators: Actuators = "physical",
        observe: Literal["sensors", "state"] = "sensors",
        scenario: Scenario = "roughness",
        speed_m_s: float = 150.0,
        speed_profile: SpeedProfile | None = None,
        control_dt_s: float = 0.005,
        substeps: int = 4,
        episode_s: float = 5.0,
        roughness_A_m: float = 1e-6,
        roughness_form: Literal["eq17", "eq16"] = "eq17",
        domain_randomization: float = 0.0,
        sensor_noise: SensorNoise | None = 1.0,
        sensor_delay_steps: int = 0,
        reward_weighting: Literal["none", "wk"] = "none",
        acc_ref_m_s2: float = 1.0,
        effort_weight: float = 0.01,
        travel_weight: float = 0.1,
        gap_weight: float = 0.1,
        damper_weight: float = 0.0,
        travel_limit_m: float = 0.04,
        min_gap_m: float = 0.005,
        max_gap_m: float | None = None,
        max_pitch_rad: float = 0.03490658503988659,
        termination_penalty: float = 50.0,
        cost_travel_m: float = 0.03,
        cost_gap_deviation_m: float = 0.02,
        preview_s: float = 0.0,
        preview_noise_m: float = 0.0,
        render_mode: None = None,
        vehicle: VehicleParams | None = None,
        **unknown: Any,
    ):
        config = PodConfig.from_arguments(locals(), unknown, also_accepted=VECTOR_ARGS)
        super().__init__(config, num_envs, max_episode_steps, autoreset_mode, parallel)


class QuarterSuspensionVectorEnv(_SuspensionVectorEnv):
    """N quarter suspensions (see :class:`~hyperloop_env.envs.pod.QuarterSuspensionEnv`), batched.

    Parameters
    ----------
    num_envs : int
        Number of pods N, at most 65,536 (``limits.MAX_NUM_ENVS``; with the state rows within 2 GiB and the
        tracks within 2 GiB in all).
    max_episode_steps : int or None
        Time limit (``gym.make_vec`` passes the registered 1000); ``episode_s`` caps it.
    autoreset_mode : AutoresetMode
        ``NEXT_STEP`` (default) or ``SAME_STEP`` (see the module docstring).
    parallel : bool
        Allow the multi-threaded compiled kernel (False: always serial).
    actuators, observe, ... :
        Keyword-only: the single env's arguments, the fields of
        :class:`~hyperloop_env.envs.config.QuarterConfig` (``render_mode`` must be None: no rendering).
    """

    single_env_cls = QuarterSuspensionEnv

    # QuarterConfig's fields after the vector env's own parameters (see PodVectorEnv)
    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        parallel: bool = True,
        *,
        actuators: Actuators = "physical",
        observe: Literal["sensors", "state"] = "sensors",
        scenario: Scenario = "roughness",
        speed_m_s: float = 150.0,
        speed_profile: SpeedProfile | None = None,
        control_dt_s: float = 0.005,
        substeps: int = 4,
        episode_s: float = 5.0,
        roughness_A_m: float = 1e-6,
        roughness_form: Literal["eq17", "eq16"] = "eq17",
        domain_randomization: float = 0.0,
        sensor_noise: SensorNoise | None = 1.0,
        sensor_delay_steps: int = 0,
        reward_weighting: Literal["none", "wk"] = "none",
        acc_ref_m_s2: float = 1.0,
        effort_weight: float = 0.01,
        travel_weight: float = 0.1,
        gap_weight: float = 0.1,
        damper_weight: float = 0.0,
        travel_limit_m: float = 0.04,
        min_gap_m: float = 0.005,
        max_gap_m: float | None = None,
        max_pitch_rad: float = 0.03490658503988659,
        termination_penalty: float = 50.0,
        cost_travel_m: float = 0.03,
        cost_gap_deviation_m: float = 0.02,
        preview_s: float = 0.0,
        preview_noise_m: float = 0.0,
        render_mode: None = None,
        quarter: QuarterParams | None = None,
        linear: bool = False,
        **unknown: Any,
    ):
        config = QuarterConfig.from_arguments(locals(), unknown, also_accepted=VECTOR_ARGS)
        super().__init__(config, num_envs, max_episode_steps, autoreset_mode, parallel)
