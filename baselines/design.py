"""Linear design of the classical baselines: compensators, the sampled plant, closed loops, LQR.

Pure functions from parameter dataclasses to python-control objects; nothing here
imports gymnasium or touches an env. :mod:`baselines.controllers` builds its
controllers from these, and the tests check them (closed-loop eigenvalues, the
Riccati cost) on the same objects.

Conventions (``hyperloop_env.physics``, REFERENCE.md §3.4)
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

import dataclasses

import control
import numpy as np
import scipy.linalg

from hyperloop_env.params import ActuatorParams, QuarterParams
from hyperloop_env.physics import quarter_state_space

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
    "body_position_estimator",
    "body_velocity_estimator",
    "sampled_plant",
    "close_loop",
    "LQRWeights",
    "LQRDesign",
    "lqr_design",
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

#: the env's per-corner observation block, state and sensor modes (``hyperloop_env.tasks``)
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


def body_position_estimator(leak_rad_s: float) -> control.StateSpace:
    """Complementary estimate of the body position z_s from the sensors ``[a_s, travel, gap]``.

    ``ẑ_s = (a_s + (2εs + ε²) y)/(s + ε)²`` with ``y = travel + gap = z_s − z_t``:
    above ε the body accelerometer integrated twice, below ε the body's position
    relative to the track (the body follows the long track waves). For exact signals
    ``ẑ_s = z_s − (2εs + ε²)/(s + ε)² z_t``: no drift, no integrator.
    """
    e = float(leak_rad_s)
    k1, k2 = 2.0 * e, e * e
    return control.ss([[-k1, 1.0], [-k2, 0.0]], [[0.0, k1, k1], [1.0, k2, k2]], [[1.0, 0.0]], [[0.0, 0.0, 0.0]],
                      inputs=["a_s", "travel", "gap"], outputs=["z_s_hat"], name="body_position_estimator")


def body_velocity_estimator(leak_rad_s: float) -> control.StateSpace:
    """Complementary estimate of the body velocity ż_s from ``[a_s, travel, gap]``.

    ``v̂_s = (a_s + ε s y)/(s + ε)`` with ``y = z_s − z_t``: the accelerometer integrated
    above ε, the rate of the body's position relative to the track below ε.
    """
    e = float(leak_rad_s)
    return control.ss([[-e]], [[1.0, -e * e, -e * e]], [[1.0]], [[0.0, e, e]],
                      inputs=["a_s", "travel", "gap"], outputs=["zdot_s_hat"], name="body_velocity_estimator")


#: discretisation methods accepted by the controllers (``control.c2d``)
DISCRETISATIONS = ("tustin", "bilinear", "zoh", "foh", "backward_diff")


def discretise(sys, dt_s: float, method: str = "tustin") -> control.StateSpace:
    """``sys`` (continuous, any LTI) as a discrete StateSpace at ``dt_s`` (``control.c2d``)."""
    return control.c2d(control.ss(sys), dt_s, method=method)


def _continuous_corner(q: QuarterParams, act: ActuatorParams):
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
    Ac, Bc = _continuous_corner(q, act)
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


# ---------------------------------------------------------------------------
# LQR


@dataclasses.dataclass(frozen=True)
class LQRWeights:
    """Weights of the LQR stage cost, on the same normalised terms as the env's reward.

    Per step ``(a_s/a_ref)² + w_x (Δ/Δ_max)² + w_h ((h−h0)/h_scale)² + w_u a_act² + w_d a_damp²``
    with ``a_s`` the body acceleration, Δ the suspension travel, h − h0 the gap
    deviation, and ``a_act``, ``a_damp`` the two actions in [-1, 1] units. The env's
    reward (``hyperloop_env.tasks``) has the same first four terms (its effort term
    is on the realised actuator force) and no damper term; ``w_d`` keeps R positive
    definite: the two forces act at the same place, so ``DᵀD`` alone is singular.
    """

    acc_ref_m_s2: float = 1.0
    travel_weight: float = 0.1
    travel_limit_m: float = 0.04
    gap_weight: float = 0.1
    gap_scale_m: float = 0.031
    effort_weight: float = 0.01
    damper_weight: float = 0.01

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ValueError(f"LQRWeights.{f.name} must be a finite number >= 0, got {v!r}")
        for name in ("acc_ref_m_s2", "travel_limit_m", "gap_scale_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"LQRWeights.{name} must be > 0, got {getattr(self, name)!r}")


@dataclasses.dataclass(frozen=True, eq=False)
class LQRDesign:
    """A discrete LQR of one corner, in the coordinates of :func:`lqr_design`.

    The control law is ``action = −K x`` (actions in [-1, 1] units, before clipping);
    the optimal cost from ``x0`` is ``x0ᵀ P x0`` with the stage cost
    ``xᵀQx + 2xᵀNu + uᵀRu``.
    """

    states: tuple
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray
    K: np.ndarray
    P: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    dt_s: float
    input_scale_N: np.ndarray
    weights: LQRWeights
    cost: str = "integral"
    """``"integral"`` or ``"sampled"``, see :func:`lqr_design`."""

    def riccati_cost(self, x0) -> float:
        """Riccati prediction ``x0ᵀ P x0`` of the infinite-horizon cost from ``x0``."""
        x0 = np.asarray(x0, dtype=float)
        return float(x0 @ self.P @ x0)

    def stage_cost(self, x, u) -> np.ndarray:
        """``xᵀQx + 2xᵀNu + uᵀRu`` for rows of ``x`` (…, n) and ``u`` (…, 2)."""
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        return (np.einsum("...i,ij,...j->...", x, self.Q, x) + 2.0 * np.einsum("...i,ij,...j->...", x, self.N, u)
                + np.einsum("...i,ij,...j->...", u, self.R, u))


def _interval_mean_weights(Ac, Bu, Cc, Dc, dt_s):
    """Mean over one ZOH step of ``|Cc ξ(t) + Dc u|²`` as ``[x; u]ᵀ W [x; u]`` (Van Loan 1978).

    With ``z = [x; u]``, ``ż = Ab z`` over the step, the integral is
    ``zᵀ (∫₀ʰ e^{Abᵀt} CbᵀCb e^{Ab t} dt) z``; Van Loan's block exponential gives it exactly.
    """
    n, m = Bu.shape
    Ab = np.zeros((n + m, n + m))
    Ab[:n, :n] = Ac
    Ab[:n, n:] = Bu
    Cb = np.hstack([Cc, Dc])
    k = n + m
    M = np.zeros((2 * k, 2 * k))
    M[:k, :k] = -Ab.T
    M[:k, k:] = Cb.T @ Cb
    M[k:, k:] = Ab
    E = scipy.linalg.expm(M * dt_s)
    W = E[k:, k:].T @ E[:k, k:] / dt_s
    return 0.5 * (W + W.T)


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


def lqr_design(q: QuarterParams, act: ActuatorParams, dt_s: float, weights: LQRWeights | None = None,
               cost: str = "integral", rk4_substeps: int | None = None) -> LQRDesign:
    """Full-state discrete LQR of one corner (``control.dlqr`` on the ZOH model at ``dt_s``).

    Coordinates ``x = [z_p − z_t, ż_p, z_s − z_t, ż_s]`` (plus the actuator force
    ``F_a`` [N] in physical mode, where the actuator has a first-order lag): the
    positions are taken relative to the track under the corner. A constant track
    offset is an equilibrium of eq. 10 (``A·[1,0,1,0]ᵀ + B_zt = 0``), so these
    coordinates have the same A and B, a track step is an initial condition, and the
    regulated quantities (gap deviation ``z_p − z_t``, travel ``z_s − z_p``) are
    states; absolute positions would make the body fight the long track waves.

    Inputs: the two actions in [-1, 1] units, ``F_cmd = a_act F_max``, ``u_d = a_damp F_d``.
    Cost outputs ``y = C x + D u``: ``a_s/a_ref`` (``a_s = A[3]·x + D u``, eq. 10b), the
    travel and the gap deviation, weighted as in :class:`LQRWeights`, plus the input
    weights ``diag(w_u, w_d)``:

    ``cost="sampled"``
        the outputs at the sample, just after the update: ``Q = CᵀC``, ``N = CᵀD``,
        ``R = DᵀD + diag(w_u, w_d)``.
    ``cost="integral"`` (default)
        the mean over the step of the same continuous cost, ``(1/h)∫ |C ξ(t) + D u|² dt``
        for the held input, computed exactly (Van Loan): the sampled-data LQR of the
        continuous design. The sampled form ignores what the body does between the
        samples; in the env (200 Hz, roughness) the integral form gives about half its
        body acceleration (see ``tests/test_baselines.py`` and the baselines report).

    ``cost="reward"``
        exactly the env's per-step cost (minus its reward, :mod:`hyperloop_env.tasks`):
        the body acceleration is the mean over the step, ``(ż_s,k+1 − ż_s,k)/h``, and the
        travel, the gap deviation and (physical mode) the lagged actuator force are taken
        at the end of the step, ``x_k+1 = A x_k + B u_k``; all are linear in ``(x_k, u_k)``,
        so the stage cost is exactly quadratic. With the env's own weights
        (``LQRWeights(travel_weight=0.1, damper_weight=<the env's, 0 by default>)``) this LQR is the optimum of the
        linear quarter env with ideal actuators (the LQ benchmark of ``docs/benchmarks.md``),
        in particular with ``rk4_substeps`` = the env's substeps, so that ``A`` and ``B`` are
        the env's own discrete dynamics (:func:`rk4_map`).

    Either way the stage cost is ``xᵀQx + 2xᵀNu + uᵀRu`` and the optimal cost from
    ``x0`` is ``x0ᵀ P x0``.
    """
    if cost not in ("integral", "sampled", "reward"):
        raise ValueError(f"lqr_design: cost must be 'integral', 'sampled' or 'reward', got {cost!r}")
    w = weights or LQRWeights()
    Ac, Bc = _continuous_corner(q, act)
    nc = Ac.shape[0]
    scale = np.array([act.force_limit_N, act.damper_force_range_N])
    Bu = Bc[:, 1:] * scale
    if rk4_substeps:
        Ad, Bd = rk4_map(Ac, Bu, dt_s, int(rk4_substeps))
    else:
        d = control.c2d(control.ss(Ac, Bu, np.eye(nc), np.zeros((nc, 2))), dt_s, method="zoh")
        Ad, Bd = np.asarray(d.A), np.asarray(d.B)
    m_s = q.secondary_mass_kg
    A4 = np.asarray(quarter_state_space(q).A)
    c_acc = np.zeros(nc)
    c_acc[:4] = A4[3]
    d_acc = np.array([-scale[0] / m_s, -scale[1] / m_s])
    if nc == 5:  # the force on the body is the lag state, not the command
        c_acc[4] = -1.0 / m_s
        d_acc[0] = 0.0
    c_travel = np.zeros(nc)
    c_travel[[0, 2]] = [-1.0, 1.0]
    c_gap = np.zeros(nc)
    c_gap[0] = 1.0
    sx = np.sqrt(w.travel_weight) / w.travel_limit_m
    sh = np.sqrt(w.gap_weight) / w.gap_scale_m
    C = np.vstack([c_acc / w.acc_ref_m_s2, sx * c_travel, sh * c_gap])
    D = np.vstack([d_acc / w.acc_ref_m_s2, np.zeros(2), np.zeros(2)])
    r = np.diag([w.effort_weight, w.damper_weight])
    if cost == "reward":
        h = float(dt_s)
        e3 = np.zeros(nc)
        e3[3] = 1.0
        I = np.eye(nc)
        rows_x = [e3 @ (Ad - I) / h / w.acc_ref_m_s2, sx * c_travel @ Ad, sh * c_gap @ Ad]
        rows_u = [e3 @ Bd / h / w.acc_ref_m_s2, sx * c_travel @ Bd, sh * c_gap @ Bd]
        if nc == 5:  # physical: the env penalises the realised (lagged) force at the end of the step
            e4 = np.zeros(nc)
            e4[4] = np.sqrt(w.effort_weight) / scale[0]
            rows_x.append(e4 @ Ad)
            rows_u.append(e4 @ Bd)
            r = np.diag([0.0, w.damper_weight])
        Cn, Dn = np.vstack(rows_x), np.vstack(rows_u)
        Q = Cn.T @ Cn
        N = Cn.T @ Dn
        R = Dn.T @ Dn + r
        R = R + 1e-12 * np.trace(R) * np.eye(2)  # keeps R > 0 when the damper is free (damper_weight = 0)
    elif cost == "sampled":
        Q = C.T @ C
        N = C.T @ D
        R = D.T @ D + r
    else:
        W = _interval_mean_weights(Ac, Bu, C, D, dt_s)
        Q = W[:nc, :nc]
        N = W[:nc, nc:]
        R = W[nc:, nc:] + r
    K, P, E = control.dlqr(Ad, Bd, Q, R, N)
    states = ("gap_dev", "zdot_p", "z_s_minus_z_t", "zdot_s") + (("F_a",) if nc == 5 else ())
    return LQRDesign(states=states, A=Ad, B=Bd, Q=Q, R=R, N=N, K=np.asarray(K), P=np.asarray(P),
                     closed_loop_eigenvalues=np.asarray(E), dt_s=float(dt_s), input_scale_N=scale, weights=w,
                     cost=cost)
