"""Classical baseline controllers for the hyperloop_env tasks (paper section 3 and textbook designs).

All of them implement Stable-Baselines3's ``predict(observation, state, episode_start,
deterministic)``, so they go through the same evaluator as a trained agent
(``stable_baselines3.common.evaluation.evaluate_policy``,
``hyperloop_env.metrics.evaluation.rollout``). Controllers never live inside the env.

>>> import gymnasium as gym, hyperloop_env
>>> from baselines import make_controller
>>> env = gym.make("hyperloop_env/QuarterSuspension-v1", actuators="ideal")
>>> ctrl = make_controller("lead_pd", env)
>>> obs, _ = env.reset(seed=0)
>>> action, _ = ctrl.predict(obs, episode_start=True)

See :mod:`baselines.controllers` for the controllers, :mod:`baselines.design`
for the linear design (discretisation, sampled plant, closed loops, LQR),
:mod:`baselines.lqg` for the LQR on a Kalman filter of the sensors and
:mod:`baselines.tuning` for the LQR's options tuned per env configuration (what the
benchmark's ``lqr`` and ``lqg`` use).
"""

from . import tuning  # noqa: F401 - registers the tuned lqr and lqg (make_controller(..., tuned=True))
from .controllers import (
    CONTROLLERS,
    Controller,
    EnvSpec,
    LeadController,
    LeadPDController,
    LinearController,
    LQRController,
    PassiveController,
    SkyhookController,
    env_spec,
    make_controller,
)
from .lqg import LQGController  # registers "lqg" in CONTROLLERS

__all__ = [
    "CONTROLLERS",
    "Controller",
    "EnvSpec",
    "LeadController",
    "LeadPDController",
    "LinearController",
    "LQRController",
    "LQGController",
    "PassiveController",
    "SkyhookController",
    "env_spec",
    "make_controller",
]
