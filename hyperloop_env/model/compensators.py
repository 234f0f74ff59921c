"""The paper's compensators and the linear corner as the env samples it (python-control objects).

Pure functions from parameter dataclasses to python-control objects; nothing here
imports gymnasium or touches an env, and nothing here is a controller design of ours:

* the compensators of paper section 3: the lead of eq. 20 with Table 3's constants
  (``LEAD_*``, :func:`lead_tf`) and the PD of Table 4 (``PD_*``, :func:`pd_tf`). They
  are the paper's published data, like Table 2's parameters in :mod:`hyperloop_env.model.params`;
* the plant side of a sampled-data loop: :func:`discretise`, the corner sampled at the
  control step (:func:`sampled_plant`), its discrete closed loop with a controller
  (:func:`close_loop`), and the env's own RK4 map (:func:`rk4_map`).

The reproduction (:mod:`hyperloop_env.reproduce`) analyses its loops with these, and
:mod:`baselines.design` re-exports them for the classical controllers (which add the
LQR design and the body estimators on top).

Conventions (``hyperloop_env.model.physics``, docs/reference.md §3.4)
----------------------------------------------------------
Per corner, state ``x = [z_p, ż_p, z_s, ż_s]`` (perturbations about equilibrium, z up).
Both control forces act between the primary (magnet package) and the body: the
primary actuator force ``F_a`` and the damper offset ``u_d`` (the damper's force is
``b_s (ż_s − ż_p) + u_d``) push the primary with ``+F`` and the body with ``−F``.

Timing of the env at the control step ``dt`` (``hyperloop_env.envs``): the action
chosen from the observation at ``t_k`` is held over ``[t_k, t_k+1)`` (zero-order
hold), and the observation at ``t_k+1`` is taken at the end of that interval, so
accelerations and the ideal actuator force seen at ``t_k+1`` contain the action of
step ``k``: the sampled plant (:func:`sampled_plant`) carries the previous action as
two extra states and has no direct feedthrough from action to observation.
"""

from __future__ import annotations

import control
import numpy as np

from hyperloop_env.model.params import ActuatorParams, QuarterParams
from hyperloop_env.model.physics import quarter_state_space

__all__ = [
    "LEAD_GAIN_N_PER_M",
    "LEAD_ZERO_RAD_S",
    "LEAD_POLE_RAD_S",
    "PD_PROPORTIONAL_N_PER_M",
    "PD_DERIVATIVE_N_S_PER_M",
    "PD_FILTER_TIME_CONSTANT_S",
    "lead_tf",
    "pd_tf",
    "discretise",
    "DISCRETISATIONS",
    "sampled_plant",
    "close_loop",
    "rk4_map",
    "STATE_BLOCK",
    "SENSOR_BLOCK",
]

# Table 3 (eq. 20): K_lead(s) = K_c (s + a_lead)/(s + b_lead)
LEAD_GAIN_N_PER_M = 1.887e6  # K_c
LEAD_ZERO_RAD_S = 0.0095  # a_lead
LEAD_POLE_RAD_S = 24.1  # b_lead
# Table 4: C(s) = K_P + K_D s/(T_f s + 1)
PD_PROPORTIONAL_N_PER_M = 510.0  # K_P
PD_DERIVATIVE_N_S_PER_M = 7e5  # K_D
PD_FILTER_TIME_CONSTANT_S = 0.004  # T_f

#: the env's per-corner observation block, state and sensor modes (``hyperloop_env.envs.tasks``)
STATE_BLOCK = ("z_p", "zdot_p", "z_s", "zdot_s", "z_t", "actuator_force")
SENSOR_BLOCK = ("air_gap_deviation", "suspension_travel", "suspension_travel_rate", "body_acceleration",
                "primary_acceleration")


def lead_tf(gain_N_per_m: float = LEAD_GAIN_N_PER_M, zero_rad_s: float = LEAD_ZERO_RAD_S,
            pole_rad_s: float = LEAD_POLE_RAD_S) -> control.TransferFunction:
    """Lead compensator of eq. 20, ``K_c (s + a)/(s + b)`` [N/m] (Table 3 by default)."""
    return control.tf([gain_N_per_m, gain_N_per_m * zero_rad_s], [1.0, pole_rad_s], name="K_lead")


def pd_tf(proportional_N_per_m: float = PD_PROPORTIONAL_N_PER_M,
          derivative_N_s_per_m: float = PD_DERIVATIVE_N_S_PER_M,
          filter_time_constant_s: float = PD_FILTER_TIME_CONSTANT_S) -> control.TransferFunction:
    """PD with a first-order derivative filter, ``K_P + K_D s/(T_f s + 1)`` [N/m] (Table 4 by default)."""
    kp, kd, tf = proportional_N_per_m, derivative_N_s_per_m, filter_time_constant_s
    return control.tf([kp * tf + kd, kp], [tf, 1.0], name="C_PD")


#: discretisation methods accepted by the controllers (``control.c2d``)
DISCRETISATIONS = ("tustin", "bilinear", "zoh", "foh", "backward_diff")


def discretise(sys, dt_s: float, method: str = "tustin") -> control.StateSpace:
    """``sys`` (continuous, any LTI) as a discrete StateSpace at ``dt_s`` (``control.c2d``)."""
    return control.c2d(control.ss(sys), dt_s, method=method)


def continuous_corner(q: QuarterParams, act: ActuatorParams):
    """Continuous corner with the actuator lag as a state in physical mode.

    Returns (A, B) with inputs ``[z_t, F_cmd, u_d]`` and the number of mechanical states (4).
    """
    lin = quarter_state_space(q)
    A4, B4 = np.asarray(lin.A), np.asarray(lin.B)  # inputs [z_t, F_a, F_d]
    tau = act.time_constant_s
    if tau <= 0.0:
        return A4, B4
    A = np.zeros((5, 5))
    A[:4, :4] = A4
    A[:4, 4] = B4[:, 1]  # the actuator's force is the lag state
    A[4, 4] = -1.0 / tau
    B = np.zeros((5, 3))
    B[:4, 0] = B4[:, 0]
    B[:4, 2] = B4[:, 2]
    B[4, 1] = 1.0 / tau
    return A, B


def sampled_plant(q: QuarterParams, act: ActuatorParams, dt_s: float, observe: str) -> control.StateSpace:
    """The linear corner as the env samples it: a discrete StateSpace at ``dt_s``.

    States ``[z_p, ż_p, z_s, ż_s, (F_a in physical mode), F_cmd,prev, u_d,prev]``;
    inputs ``[z_t, F_cmd, u_d]`` [m, N, N] held over the step; outputs the env's
    observation block of one corner at the sample (:data:`STATE_BLOCK` or
    :data:`SENSOR_BLOCK`, without noise or delay). The z_t input is treated as held
    over the step (exact for steps, an approximation for roughness); the physical
    damper's dissipativity projection and the force limit are not in this linear model.
    """
    if observe not in ("state", "sensors"):
        raise ValueError(f"observe must be 'state' or 'sensors', got {observe!r}")
    Ac, Bc = continuous_corner(q, act)
    nc = Ac.shape[0]
    d = control.c2d(control.ss(Ac, Bc, np.eye(nc), np.zeros((nc, 3))), dt_s, method="zoh")
    Ad, Bd = np.asarray(d.A), np.asarray(d.B)
    n = nc + 2
    A = np.zeros((n, n))
    A[:nc, :nc] = Ad
    A[:nc, nc:] = 0.0
    B = np.zeros((n, 3))
    B[:nc] = Bd
    B[nc, 1] = 1.0  # F_cmd,prev <- F_cmd
    B[nc + 1, 2] = 1.0  # u_d,prev <- u_d
    # force on the primary from the actuator: the lag state, or the held command (ideal)
    fa = np.zeros(n)
    if nc == 5:
        fa[4] = 1.0
    else:
        fa[nc] = 1.0
    ud = np.zeros(n)
    ud[nc + 1] = 1.0
    m_p, m_s = q.primary_mass_kg, q.secondary_mass_kg
    k_m = q.magnetic_stiffness_N_per_m
    A4 = np.asarray(quarter_state_space(q).A)

    def mech(row4):
        r = np.zeros(n)
        r[:4] = row4
        return r

    e = np.eye(4)
    if observe == "state":
        C = np.vstack([mech(e[0]), mech(e[1]), mech(e[2]), mech(e[3]), np.zeros(n), fa])
        D = np.zeros((6, 3))
        D[4, 0] = 1.0  # z_t is observed as is
        outputs = list(STATE_BLOCK)
    else:
        acc_s = mech(A4[3]) - (fa + ud) / m_s  # eq. 10b
        acc_p = mech(A4[1]) + (fa + ud) / m_p  # eq. 10a; + k_m z_t / m_p below
        C = np.vstack([mech(e[0]), mech(e[2] - e[0]), mech(e[3] - e[1]), acc_s, acc_p])
        D = np.zeros((5, 3))
        D[0, 0] = -1.0  # h − h0 = z_p − z_t
        D[4, 0] = k_m / m_p
        outputs = list(SENSOR_BLOCK)
    states = ["z_p", "zdot_p", "z_s", "zdot_s"] + (["F_a"] if nc == 5 else []) + ["F_cmd_prev", "u_d_prev"]
    return control.ss(A, B, C, D, dt_s, inputs=["z_t", "F_cmd", "u_d"], outputs=outputs, states=states,
                      name="sampled_corner")


def close_loop(plant: control.StateSpace, controller: control.StateSpace) -> control.StateSpace:
    """Discrete closed loop of :func:`sampled_plant` and a controller ``y -> [F_cmd, u_d]`` [N].

    ``controller`` maps the plant's outputs (the observation block) to the two forces;
    the loop is ``u = controller(y)`` (positive feedback: the controller carries its
    own signs). Input ``z_t``; outputs the plant's outputs then ``[F_cmd, u_d]``.
    The plant has no feedthrough from u to y, so there is no algebraic loop.
    """
    Ap, Bp, Cp, Dp = (np.asarray(m) for m in (plant.A, plant.B, plant.C, plant.D))
    Ac, Bc, Cc, Dc = (np.asarray(m) for m in (controller.A, controller.B, controller.C, controller.D))
    if np.any(Dp[:, 1:]):
        raise ValueError("close_loop: the plant must have no feedthrough from the control inputs")
    Bw, Bu = Bp[:, :1], Bp[:, 1:]
    Dw = Dp[:, :1]
    npl, nco = Ap.shape[0], Ac.shape[0]
    A = np.block([[Ap + Bu @ Dc @ Cp, Bu @ Cc], [Bc @ Cp, Ac]]) if nco else Ap + Bu @ Dc @ Cp
    B = np.vstack([Bw + Bu @ Dc @ Dw, Bc @ Dw]) if nco else Bw + Bu @ Dc @ Dw
    Cy = np.hstack([Cp, np.zeros((Cp.shape[0], nco))])
    Cu = np.hstack([Dc @ Cp, Cc]) if nco else Dc @ Cp
    C = np.vstack([Cy, Cu])
    D = np.vstack([Dw, Dc @ Dw])
    return control.ss(A, B, C, D, plant.dt, inputs=["z_t"], outputs=list(plant.output_labels) + ["F_cmd", "u_d"],
                      name="closed_loop")


def rk4_map(Ac, Bc, dt_s: float, substeps: int):
    """The exact discrete map of ``substeps`` classical RK4 steps over ``dt_s`` with the input held.

    For ``ẋ = A x + B u`` one RK4 step of size h is ``x ← T(hA) x + h S(hA) B u`` with
    ``T(Z) = I + Z + Z²/2 + Z³/6 + Z⁴/24`` and ``S(Z) = I + Z/2 + Z²/6 + Z³/24``: the env's own
    discretisation (the ZOH of ``control.c2d`` differs from it by RK4's error, ~1 % per step in
    the fast damper mode at the default 1.25 ms).
    """
    Ac, Bc = np.asarray(Ac, float), np.asarray(Bc, float)
    n = Ac.shape[0]
    h = dt_s / substeps
    Z = h * Ac
    I = np.eye(n)
    Z2 = Z @ Z
    Z3 = Z2 @ Z
    T = I + Z + Z2 / 2 + Z3 / 6 + Z3 @ Z / 24
    S = I + Z / 2 + Z2 / 6 + Z3 / 24
    G = h * S @ Bc
    Ad, Bd = np.eye(n), np.zeros_like(Bc)
    for _ in range(substeps):
        Ad, Bd = T @ Ad, T @ Bd + G
    return Ad, Bd
