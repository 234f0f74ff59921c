"""Stable-Baselines3 ``VecEnv`` over the native (batched) vector envs.

SB3 steps a ``VecEnv``: ``reset() -> obs``, ``step(actions) -> (obs, rewards,
dones, infos)`` with one info dict per env, and a finished env already reset, its
last observation in ``infos[i]["terminal_observation"]``. That is Gymnasium's
``SAME_STEP`` autoreset, so :class:`SB3VecEnvAdapter` wraps a native vector env
built with ``autoreset_mode=AutoresetMode.SAME_STEP`` and only translates; the N
pods still advance in one compiled call, unlike ``DummyVecEnv`` over N single envs.

Example
-------
>>> from stable_baselines3 import PPO
>>> from stable_baselines3.common.vec_env import VecMonitor
>>> from hyperloop_env.envs.sb3 import make_sb3_vec_env
>>> venv = VecMonitor(make_sb3_vec_env("hyperloop_env/HyperloopPod-v1", n_envs=8, seed=0))
>>> model = PPO("MlpPolicy", venv).learn(2048)  # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from hyperloop_env.envs.config import Actuators, PodConfig, QuarterConfig, Scenario, SensorNoise, SpeedProfile
from hyperloop_env.model.params import QuarterParams, VehicleParams

__all__ = ["SB3VecEnvAdapter", "make_sb3_vec_env"]

#: attributes that differ between the pods of a native vector env, read per pod from its core
_PER_POD_ATTRS = {
    "physics_state": lambda core, i: core.states[i].copy(),
    "params": lambda core, i: core.params[i].copy(),
}


class SB3VecEnvAdapter(VecEnv):
    """SB3 ``VecEnv`` over a native vector env (``PodVectorEnv`` or ``QuarterSuspensionVectorEnv``).

    Parameters
    ----------
    venv : gymnasium.vector.VectorEnv
        Built with ``autoreset_mode=AutoresetMode.SAME_STEP`` (checked).

    Notes
    -----
    * ``reset()`` uses the seeds set by :meth:`seed` (once, as ``DummyVecEnv`` does)
      and the options of :meth:`set_options` (one dict shared by all pods).
    * ``step_wait()`` returns float32 rewards, bool dones, and infos that are empty
      dicts except for the envs whose episode ended: those carry the last step's
      info (the physical signals and reward terms, as the single env's ``info``),
      ``terminal_observation`` and ``TimeLimit.truncated`` (truncated, not terminated).
    * The pods share one vector env, so :meth:`get_attr` / :meth:`env_method` act on
      that env and repeat its answer for each index, and :meth:`set_attr` sets it for
      all pods at once; the exceptions are the per-pod attributes ``physics_state``
      and ``params``, read from each pod.
    """

    def __init__(self, venv: gym.vector.VectorEnv):
        mode = venv.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"SB3VecEnvAdapter needs a vector env with autoreset_mode=AutoresetMode.SAME_STEP, got {mode!r}"
            )
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    # ------------------------------------------------------------------ SB3 API
    def reset(self) -> np.ndarray:
        seeds = list(self._seeds)
        options = self._options
        opt = options[0] if options and options[0] else None
        if any(o != options[0] for o in options):
            raise ValueError("SB3VecEnvAdapter: the pods share one vector env; set the same reset options for all")
        if all(s is None for s in seeds):
            obs, _ = self.venv.reset(options=opt)  # the pods' generators go on
        elif all(s is not None for s in seeds):
            obs, _ = self.venv.reset(seed=[int(s) for s in seeds], options=opt)
        else:
            # some pods seeded, some not (DummyVecEnv: None keeps that env's generator going);
            # the native reset would reseed a None pod from OS entropy, so seed the others directly
            core = self.venv.unwrapped.core
            for i, s in enumerate(seeds):
                if s is not None:
                    core.seed(i, int(s))
            obs, _ = self.venv.reset(options=opt)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = np.logical_or(terminated, truncated)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final_obs = info["final_obs"]
            final_info = info["final_info"]
            for i in np.flatnonzero(dones):
                d = dict(final_info[i]) if final_info[i] is not None else {}
                d["terminal_observation"] = final_obs[i]
                d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                infos[i] = d
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seeds for the next :meth:`reset`: pod i gets ``seed + i`` (random when None)."""
        return list(super().seed(seed))

    # ------------------------------------------------------------------ attributes
    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, (int, np.integer)):
            return [int(indices)]
        if isinstance(indices, Iterable):
            return [int(i) for i in indices]
        raise TypeError(f"indices must be None, an int or an iterable of ints, got {indices!r}")

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        idx = self._indices(indices)
        if attr_name in _PER_POD_ATTRS:
            core = self.venv.unwrapped.core
            return [_PER_POD_ATTRS[attr_name](core, i) for i in idx]
        target = self.venv
        if not hasattr(target, attr_name):
            target = self.venv.unwrapped
        value = getattr(target, attr_name)  # raises AttributeError, as SB3 expects
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        idx = self._indices(indices)
        if sorted(idx) != list(range(self.num_envs)):
            raise ValueError(
                f"SB3VecEnvAdapter: the pods share one vector env; set_attr({attr_name!r}) applies to all of them, "
                f"not to indices {idx}"
            )
        setattr(self.venv.unwrapped, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        idx = self._indices(indices)
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self):
        raise NotImplementedError("the native vector env does not render; render a single env (gym.make)")

    def __repr__(self) -> str:
        return f"SB3VecEnvAdapter({self.venv!r})"


# the env arguments of make_sb3_vec_env: those of both envs, each with its config's default
_ENV_DEFAULTS = {f.name: f.default for cls in (PodConfig, QuarterConfig) for f in dataclasses.fields(cls)}


def make_sb3_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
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
    quarter: QuarterParams | None = None,
    linear: bool = False,
    max_episode_steps: int | None = None,
    **unknown: Any,
) -> SB3VecEnvAdapter:
    """An SB3 ``VecEnv`` of ``n_envs`` pods of ``env_id``, stepped in one batched call.

    Parameters
    ----------
    env_id : str
        A registered id with a ``vector_entry_point``, e.g. ``"hyperloop_env/HyperloopPod-v1"``.
    n_envs : int
        Number of pods.
    seed : int or None
        Pod i is seeded with ``seed + i`` at the first ``reset()``.
    actuators, observe, ..., vehicle, quarter, linear :
        Keyword-only env arguments (see :class:`~hyperloop_env.envs.pod.PodEnv`): the fields of
        :class:`~hyperloop_env.envs.config.PodConfig` and :class:`~hyperloop_env.envs.config.QuarterConfig`.
        Those left at their default are not passed on, so ``vehicle`` goes only to the pod and
        ``quarter`` and ``linear`` only to the quarter suspension (the env rejects the other's).
    max_episode_steps : int or None
        Time limit; None: the registered one.
    **unknown
        Passed on to the env, which rejects the names it does not take (a TypeError listing those it does).
    """
    arguments = locals()
    # only what differs from the defaults: the env id decides which of vehicle / quarter, linear apply
    env_kwargs = {name: arguments[name] for name, default in _ENV_DEFAULTS.items() if arguments[name] is not default}
    if max_episode_steps is not None:
        env_kwargs["max_episode_steps"] = max_episode_steps
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs, **unknown)
    adapter = SB3VecEnvAdapter(venv)
    if seed is not None:
        adapter.seed(seed)
    return adapter
