"""Classical controllers for the hyperloop_env suspension tasks, behind SB3's ``predict``.

``make_controller(name, env, **options)`` builds one of

========== ==============================================================================
name       controller
========== ==============================================================================
passive    zero action: the passive suspension of Table 2 (actuator off, damper at b_s)
lead       lead compensator of eq. 20 / Table 3 on the primary actuator (paper section 3.1)
lead_pd    lead plus the PD of Table 4 on the secondary damper (paper section 3.2)
skyhook    skyhook / groundhook / hybrid damper on the secondary (``mode=...``)
lqr        discrete full-state LQR of each corner (needs ``observe="state"``)
lqg        the LQR's gain on a steady-state Kalman filter of the sensors (:mod:`baselines.lqg`)
========== ==============================================================================

``lqr`` and ``lqg`` are built here with the options given (the defaults otherwise, or
``tuned=True`` for the options :mod:`baselines.tuning` holds for the env's configuration:
it registers their tuned factories in :data:`TUNED_CONTROLLERS`, and ``import baselines``
imports it); the benchmark's ``lqr`` and ``lqg`` (:mod:`baselines.plugin`) are the tuned ones.

Every controller reads what it needs (spaces, control step, number of corners,
actuator limits, observation mode, nominal parameters) from the env it is built
on, and keeps no reference to it (the env may be closed afterwards). It works for
one observation ``(n_obs,)`` or a batch ``(N, n_obs)`` (a vector env, SB3's
``evaluate_policy``), returning float32 actions in [-1, 1] with the same leading
shape. Filters keep one state per env, reset at ``episode_start`` (and on the first
call, or when the batch size changes), all starting at rest: the envs start at
equilibrium.

Action scaling (``hyperloop_env.model.params.ActuatorParams``): per corner
``[F_cmd / F_max, u_d / F_d]``, with the damper's force on the primary
``b_s (ż_s − ż_p) + u_d`` and its reaction on the body; the actuator's force acts
between the same two bodies (docs/reference.md §3.4). In ``actuators="physical"`` the env
saturates the command at ±F_max (the action is clipped to [-1, 1]), lags it
(30 Hz) and projects the damper's force onto the dissipative set
``{c (ż_s − ż_p) : c_min ≤ c ≤ c_max}``; the controllers only clip to [-1, 1].

Anti-windup. None of these controllers integrates: the lead's pole is at
−b_lead = −24.1 rad/s, the PD's at −1/T_f, the sensor-mode body estimators' at
−``leak_rad_s``, and the LQR and the state skyhook are static gains. Their states are driven by the measurements only,
never by the (saturated) output, so saturation cannot wind them up: it only opens
the loop while it lasts. We therefore clip the output and do nothing else.

Linear analysis (:meth:`LinearController.closed_loop`) uses the linear corner of
eq. 10 at the nominal parameters (the mean of any domain randomisation), the
env's control step and actuator lag, and neither the force limit nor the damper's
projection.
"""

from __future__ import annotations

from .base import (
    DEFAULT_LEAK_RAD_S,
    Controller,
    EnvSpec,
    LinearController,
    PassiveController,
    env_spec,
)
from .lead import LeadController, LeadPDController
from .lqr import DEFAULT_LQR_TRAVEL_WEIGHT, LQRController, lqr_design_for, lqr_options  # noqa: F401 - public
from .skyhook import DEFAULT_GROUND_DAMPING_N_S_PER_M, DEFAULT_SKY_DAMPING_N_S_PER_M, SkyhookController

__all__ = [
    "CONTROLLERS",
    "TUNED_CONTROLLERS",
    "EnvSpec",
    "env_spec",
    "make_controller",
    "register_tuned",
    "Controller",
    "PassiveController",
    "LinearController",
    "LeadController",
    "LeadPDController",
    "SkyhookController",
    "LQRController",
    "DEFAULT_SKY_DAMPING_N_S_PER_M",
    "DEFAULT_GROUND_DAMPING_N_S_PER_M",
    "DEFAULT_LEAK_RAD_S",
    "DEFAULT_LQR_TRAVEL_WEIGHT",
]


#: name -> controller class (:mod:`baselines.lqg` adds ``lqg``)
CONTROLLERS = {
    "passive": PassiveController,
    "lead": LeadController,
    "lead_pd": LeadPDController,
    "skyhook": SkyhookController,
    "lqr": LQRController,
}

#: name -> ``factory(env, **options)`` of the controllers with options tuned to the env's configuration
#: (``make_controller(name, env, tuned=True)``); :mod:`baselines.tuning` registers ``lqr`` and ``lqg``
TUNED_CONTROLLERS = {}


def register_tuned(name: str, factory) -> None:
    """Make ``make_controller(name, env, tuned=True, **options)`` return ``factory(env, **options)``."""
    TUNED_CONTROLLERS[name] = factory


def make_controller(name: str, env, tuned: bool = False, **options) -> Controller:
    """Build the classical controller ``name`` for ``env``.

    Parameters
    ----------
    name : {"passive", "lead", "lead_pd", "skyhook", "lqr", "lqg"}
    env
        A hyperloop_env env: single (wrapped or not), native vector env, or an SB3
        VecEnv over them. Everything is read from its core (spaces, control step,
        corners, actuators, observation mode, nominal parameters, reward weights).
    tuned
        ``lqr`` and ``lqg`` only: start from the options tuned for the env's
        configuration (:func:`baselines.tuning.tuned_lqr_options`; the options given
        override them). Default False: the class defaults.
    **options
        Controller options (see each class); unknown names raise ValueError.

    Examples
    --------
    >>> import gymnasium as gym, hyperloop_env
    >>> from baselines import make_controller
    >>> env = gym.make("hyperloop_env/HyperloopPod-v1", actuators="ideal", observe="state")
    >>> ctrl = make_controller("lqr", env)
    >>> obs, _ = env.reset(seed=0)
    >>> action, _ = ctrl.predict(obs, episode_start=True)
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
    cls = CONTROLLERS[name]
    unknown = sorted(set(options) - set(cls.OPTION_NAMES))
    if unknown:
        accepted = ", ".join(cls.OPTION_NAMES) or "none"
        raise ValueError(f"{name}: unknown option(s) {unknown}; accepted: {accepted}")
    if tuned:
        if name not in TUNED_CONTROLLERS:
            raise ValueError(f"{name}: only {' and '.join(TUNED_CONTROLLERS)} have tuned options (tuned=True)")
        return TUNED_CONTROLLERS[name](env, **options)
    spec = env_spec(env)
    return cls(spec, **options)
