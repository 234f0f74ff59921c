"""Linear design of the classical baselines: body estimators and the LQR, on the paper's linear tools.

Pure functions from parameter dataclasses to python-control objects; nothing here
imports gymnasium or touches an env. :mod:`baselines.controllers` builds its
controllers from these, and the tests check them (closed-loop eigenvalues, the
Riccati cost) on the same objects.

The paper's compensators (the lead of eq. 20 / Table 3, the PD of Table 4) and the
plant-side tools (:func:`discretise`, :func:`sampled_plant`, :func:`close_loop`,
:func:`rk4_map`, :data:`STATE_BLOCK`, :data:`SENSOR_BLOCK`) live in
:mod:`hyperloop_env.model.compensators`, where the reproduction uses them too; this module
re-exports them, so ``baselines.design.sampled_plant`` and the others keep working.
What is ours is here: the complementary body estimators and the LQR design.

Conventions (state, force placement, timing of the sampled plant): see :mod:`hyperloop_env.model.compensators`.
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import scipy.linalg

from hyperloop_env.metrics.criteria import weighting_sos
from hyperloop_env.model.compensators import (
    DISCRETISATIONS,
    LEAD_GAIN_N_PER_M,
    LEAD_POLE_RAD_S,
    LEAD_ZERO_RAD_S,
    PD_DERIVATIVE_N_S_PER_M,
    PD_FILTER_TIME_CONSTANT_S,
    PD_PROPORTIONAL_N_PER_M,
    SENSOR_BLOCK,
    STATE_BLOCK,
    close_loop,
    continuous_corner,
    discretise,
    lead_tf,
    pd_tf,
    rk4_map,
)
from hyperloop_env.model.compensators import sampled_plant as _sampled_plant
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
    "body_position_estimator",
    "body_velocity_estimator",
    "sampled_plant",
    "close_loop",
    "LQRWeights",
    "LQRDesign",
    "LQR_COSTS",
    "LQR_DAMPER_MODES",
    "corner_model",
    "wk_filter",
    "lqr_design",
    "STATE_BLOCK",
    "SENSOR_BLOCK",
]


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


def sampled_plant(q: QuarterParams, act: ActuatorParams, dt_s: float, observe: str,
                  damper_lag: bool = False) -> control.StateSpace:
    """The linear corner as the env samples it (:func:`hyperloop_env.model.compensators.sampled_plant`).

    With ``damper_lag`` (and a damper lag in ``act``, physical mode) the damper's offset
    reaches the corner through its first-order lag (ActuatorParams.damper_bandwidth_hz,
    a state ``u_d_lag`` after ``F_a``), as in the env; without, as the linear module's
    plant, the command acts at once. Inputs ``[z_t, F_cmd, u_d]``, outputs the
    observation block, as there.
    """
    tau_d = act.damper_time_constant_s
    if not damper_lag or tau_d <= 0.0:
        return _sampled_plant(q, act, dt_s, observe)
    if observe not in ("state", "sensors"):
        raise ValueError(f"observe must be 'state' or 'sensors', got {observe!r}")
    A5, B5 = continuous_corner(q, act)
    nc = A5.shape[0] + 1
    Ac = np.zeros((nc, nc))
    Ac[:-1, :-1] = A5
    Ac[:-1, -1] = B5[:, 2]  # the damper's offset is the lag state
    Ac[-1, -1] = -1.0 / tau_d
    Bc = np.zeros((nc, 3))
    Bc[:-1, :2] = B5[:, :2]
    Bc[-1, 2] = 1.0 / tau_d
    d = control.c2d(control.ss(Ac, Bc, np.eye(nc), np.zeros((nc, 3))), dt_s, method="zoh")
    n = nc + 2
    A = np.zeros((n, n))
    A[:nc, :nc] = np.asarray(d.A)
    B = np.zeros((n, 3))
    B[:nc] = np.asarray(d.B)
    B[nc, 1] = 1.0  # F_cmd,prev <- F_cmd
    B[nc + 1, 2] = 1.0  # u_d,prev <- u_d
    fa = np.zeros(n)
    fa[4] = 1.0
    ud = np.zeros(n)
    ud[5] = 1.0
    A4 = np.asarray(quarter_state_space(q).A)

    def mech(row4):
        r = np.zeros(n)
        r[:4] = row4
        return r

    e = np.eye(4)
    if observe == "state":
        C = np.vstack([mech(e[0]), mech(e[1]), mech(e[2]), mech(e[3]), np.zeros(n), fa])
        D = np.zeros((6, 3))
        D[4, 0] = 1.0
        outputs = list(STATE_BLOCK)
    else:
        m_p, m_s = q.primary_mass_kg, q.secondary_mass_kg
        C = np.vstack([mech(e[0]), mech(e[2] - e[0]), mech(e[3] - e[1]), mech(A4[3]) - (fa + ud) / m_s,
                       mech(A4[1]) + (fa + ud) / m_p])
        D = np.zeros((5, 3))
        D[0, 0] = -1.0
        D[4, 0] = q.magnetic_stiffness_N_per_m / m_p
        outputs = list(SENSOR_BLOCK)
    states = ["z_p", "zdot_p", "z_s", "zdot_s", "F_a", "u_d_lag", "F_cmd_prev", "u_d_prev"]
    return control.ss(A, B, C, D, dt_s, inputs=["z_t", "F_cmd", "u_d"], outputs=outputs, states=states,
                      name="sampled_corner_damper_lag")


# ---------------------------------------------------------------------------
# LQR


#: cost forms of :func:`lqr_design`
LQR_COSTS = ("integral", "sampled", "reward", "wk")
#: who sets the damper in :func:`lqr_design`: the LQR, or a fixed coefficient
LQR_DAMPER_MODES = ("lqr", "fixed")


def check_weights(weights, positive=()) -> None:
    """Every field of the weights dataclass ``weights`` a finite number >= 0, those in ``positive`` > 0."""
    name = type(weights).__name__
    for f in dataclasses.fields(weights):
        v = getattr(weights, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
            raise ValueError(f"{name}.{f.name} must be a finite number >= 0, got {v!r}")
    for field in positive:
        if getattr(weights, field) <= 0:
            raise ValueError(f"{name}.{field} must be > 0, got {getattr(weights, field)!r}")


@dataclasses.dataclass(frozen=True)
class LQRWeights:
    """Weights of the LQR stage cost, on the same normalised terms as the env's reward.

    Per step ``(a_s/a_ref)² + w_x (Δ/Δ_max)² + w_h ((h−h0)/h_scale)² + w_u a_act² + w_d a_damp²``
    with ``a_s`` the body acceleration, Δ the suspension travel, h − h0 the gap
    deviation, and ``a_act``, ``a_damp`` the two actions in [-1, 1] units. The env's
    reward (``hyperloop_env.envs.tasks``) has the same first four terms (its effort term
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
        check_weights(self, positive=("acc_ref_m_s2", "travel_limit_m", "gap_scale_m"))


@dataclasses.dataclass(frozen=True, eq=False)
class LQRDesign:
    """A discrete LQR of one corner, in the coordinates of :func:`lqr_design`.

    The control law is ``action = −K x`` (both actions, in [-1, 1] units, before
    clipping; with ``damper="fixed"`` the damper row is the fixed law, not an LQR
    output); the optimal cost from ``x0`` is ``x0ᵀ P x0`` with the stage cost
    ``xᵀQx + 2xᵀNu + uᵀRu``, and ``x+ = A x + B u``.

    The first :attr:`n_measured` states are read from the env's state observation;
    the others are internal to the controller, which computes them exactly from the
    observations and its own (clipped) actions: the damper's realised command ``u_d``
    (its first-order lag, :attr:`lag_decay` per step) and the states ``wk_*`` of the
    evaluator's Wk filter (:attr:`wk_filter`) driven by the body acceleration over
    each step, ``(ż_s,k − ż_s,k−1)/dt``.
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
    """``"integral"``, ``"sampled"``, ``"reward"`` or ``"wk"``, see :func:`lqr_design`."""
    damper: str = "lqr"
    """``"lqr"`` (the LQR commands the damper) or ``"fixed"`` (a fixed coefficient, the LQR the actuator only)."""
    damper_coefficient_N_s_per_m: float | None = None
    """The fixed damper's coefficient c (``damper="fixed"``): the command is ``(c − b_s)(ż_s − ż_p)``."""
    n_measured: int = 4
    """Leading states read from the state observation (4, or 5 with the actuator force F_a)."""
    lag_decay: float = 0.0
    """``e^(−dt/τ_d)`` of the damper's lag state ``u_d`` (when it is a state)."""
    wk_filter: tuple | None = None
    """``(A_w, B_w, C_w, D_w)`` of the discrete Wk filter (``cost="wk"``), else None."""
    continuous_A: np.ndarray | None = None
    """The continuous corner of :func:`corner_model` (the states before any ``wk_*``), inputs in action units."""
    continuous_B: np.ndarray | None = None
    track_velocity_input: np.ndarray | None = None
    """How the track's vertical velocity ż_t enters the continuous corner (``ẋ = A x + B u + g ż_t``)."""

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

    @property
    def lag_index(self) -> int | None:
        """Index of the damper's lag state ``u_d`` [N], or None."""
        return self.states.index("u_d") if "u_d" in self.states else None

    @property
    def n_wk(self) -> int:
        """Number of Wk filter states (the last ones)."""
        return 0 if self.wk_filter is None else self.wk_filter[0].shape[0]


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


def wk_filter(dt_s: float):
    """The evaluator's ISO 2631-1 Wk filter at the control step, as a discrete state space.

    :func:`hyperloop_env.metrics.criteria.weighting_sos` (what
    :func:`hyperloop_env.metrics.criteria.weighted_rms` runs) as a cascade of its biquads in
    transposed direct form II, the form of ``scipy.signal.sosfilt``: from rest, the
    same output. Returns ``(A (n, n), B (n,), C (n,), D float)``:
    ``w_k = A w_k−1 + B a_k``, ``y_k = C w_k−1 + D a_k``.
    """
    sos = weighting_sos("wk", 1.0 / dt_s)
    A = np.zeros((0, 0))
    B = np.zeros(0)
    C = np.zeros(0)
    D = 1.0
    for b0, b1, b2, _, a1, a2 in sos:
        Ai = np.array([[-a1, 1.0], [-a2, 0.0]])
        Bi = np.array([b1 - a1 * b0, b2 - a2 * b0])
        Ci = np.array([1.0, 0.0])
        n = A.shape[0]
        A2 = np.zeros((n + 2, n + 2))
        A2[:n, :n] = A
        A2[n:, :n] = np.outer(Bi, C)
        A2[n:, n:] = Ai
        B = np.concatenate([B, Bi * D])
        C = np.concatenate([b0 * C, Ci])
        A, D = A2, b0 * D
    return A, B, C, float(D)


def corner_model(q: QuarterParams, act: ActuatorParams, damper_lag: bool = False):
    """The continuous corner in the LQR's coordinates, inputs in action units.

    States ``[z_p − z_t, ż_p, z_s − z_t, ż_s]``, then the actuator force ``F_a`` [N]
    (physical mode: its first-order lag), then with ``damper_lag`` (and a damper lag in
    ``act``) the damper's realised command ``u_d`` [N] behind its first-order lag
    (ActuatorParams.damper_bandwidth_hz). Inputs ``[a_act, a_damp]`` in [-1, 1] units.

    Returns ``(A, B, g, states)``: ``ẋ = A x + B u + g ż_t`` with ż_t the track's vertical
    velocity under the corner (positions relative to the track: a constant track offset is
    an equilibrium, ``A·[1,0,1,0]ᵀ + B_zt = 0``, so ż_t enters as ``g = −[1, 0, 1, 0, …]``).
    """
    Ac, Bc = continuous_corner(q, act)
    nc = Ac.shape[0]
    scale = np.array([act.force_limit_N, act.damper_force_range_N])
    Bu = Bc[:, 1:] * scale
    states = ("gap_dev", "zdot_p", "z_s_minus_z_t", "zdot_s") + (("F_a",) if nc == 5 else ())
    tau_d = act.damper_time_constant_s
    if damper_lag and tau_d > 0.0:
        A = np.zeros((nc + 1, nc + 1))
        A[:nc, :nc] = Ac
        A[:nc, nc] = Bc[:, 2]  # the damper's offset force is the lag state
        A[nc, nc] = -1.0 / tau_d
        B = np.zeros((nc + 1, 2))
        B[:nc, 0] = Bu[:, 0]
        B[nc, 1] = scale[1] / tau_d
        Ac, Bu = A, B
        states += ("u_d",)
    g = np.zeros(len(states))
    g[[0, 2]] = -1.0
    return Ac, Bu, g, states


def _check_damper(q: QuarterParams, act: ActuatorParams, damper, damper_coefficient_N_s_per_m):
    if damper not in LQR_DAMPER_MODES:
        raise ValueError(f"lqr_design: damper must be one of {', '.join(LQR_DAMPER_MODES)}, got {damper!r}")
    if damper == "lqr":
        if damper_coefficient_N_s_per_m is not None:
            raise ValueError("lqr_design: damper_coefficient_N_s_per_m is the fixed damper's (damper='fixed')")
        return None
    c = q.secondary_damping_N_s_per_m if damper_coefficient_N_s_per_m is None else damper_coefficient_N_s_per_m
    if isinstance(c, bool) or not isinstance(c, (int, float, np.floating, np.integer)) or not np.isfinite(c) or c < 0:
        raise ValueError(f"lqr_design: damper_coefficient_N_s_per_m must be a finite number >= 0, got {c!r}")
    if act.mode == "physical" and not act.damper_min_N_s_per_m <= c <= act.damper_max_N_s_per_m:
        raise ValueError(f"lqr_design: the physical damper realises coefficients in [{act.damper_min_N_s_per_m:g}, "
                         f"{act.damper_max_N_s_per_m:g}] N s/m, got damper_coefficient_N_s_per_m={c!r}")
    return float(c)


def lqr_design(q: QuarterParams, act: ActuatorParams, dt_s: float, weights: LQRWeights | None = None,
               cost: str = "integral", rk4_substeps: int | None = None, damper: str = "lqr",
               damper_coefficient_N_s_per_m: float | None = None, damper_lag: bool = False) -> LQRDesign:
    """Full-state discrete LQR of one corner (``control.dlqr`` on the ZOH model at ``dt_s``).

    Coordinates ``x = [z_p − z_t, ż_p, z_s − z_t, ż_s]`` (plus the actuator force
    ``F_a`` [N] in physical mode, where the actuator has a first-order lag), see
    :func:`corner_model`: the positions are taken relative to the track under the
    corner. A constant track offset is an equilibrium of eq. 10, so these coordinates
    have the same A and B, a track step is an initial condition, and the regulated
    quantities (gap deviation ``z_p − z_t``, travel ``z_s − z_p``) are states; absolute
    positions would make the body fight the long track waves.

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
        body acceleration (see ``tests/baselines/test_baselines.py`` and the baselines report).
    ``cost="reward"``
        exactly the env's per-step cost (minus its reward, :mod:`hyperloop_env.envs.tasks`):
        the body acceleration is the mean over the step, ``(ż_s,k+1 − ż_s,k)/h``, and the
        travel, the gap deviation and (physical mode) the lagged actuator force are taken
        at the end of the step, ``x_k+1 = A x_k + B u_k``; all are linear in ``(x_k, u_k)``,
        so the stage cost is exactly quadratic. With the env's own weights
        (``LQRWeights(travel_weight=0.1, damper_weight=<the env's, 0 by default>)``) this LQR is the optimum of the
        linear quarter env with ideal actuators (the LQ benchmark of ``docs/benchmarks.md``),
        in particular with ``rk4_substeps`` = the env's substeps, so that ``A`` and ``B`` are
        the env's own discrete dynamics (:func:`rk4_map`).
    ``cost="wk"``
        the evaluator's comfort metric: the step-mean body acceleration of ``"reward"``
        through the evaluator's discrete ISO 2631-1 Wk filter (:func:`wk_filter`, whose
        states are appended to x), ``(y_wk/a_ref)²``, plus the travel and gap terms at
        the end of the step and the input weights.

    The damper:

    ``damper="lqr"`` (default)
        the LQR commands both the actuator and the damper.
    ``damper="fixed"``
        the damper is held at the coefficient c = ``damper_coefficient_N_s_per_m``
        (default b_s: passive), ``u_d = (c − b_s)(ż_s − ż_p)`` sampled and held, which the
        physical damper realises exactly for c in its range [c_min, c_max] (a semi-active
        damper can only dissipate: an LQR's free damper command is mostly projected away);
        the LQR designs the actuator alone on that corner. The damper weight does not apply.
    ``damper_lag=True``
        the damper's first-order lag (physical mode, 10 Hz) is a state ``u_d`` of the
        model; otherwise the command is taken to act at once.

    Either way the stage cost is ``xᵀQx + 2xᵀNu + uᵀRu`` over both inputs and the
    optimal cost from ``x0`` is ``x0ᵀ P x0``; with a fixed damper, of the closed loop
    over the actuator's input alone (Q, N, R still over both inputs, the damper's row
    of K the fixed law).
    """
    if cost not in LQR_COSTS:
        raise ValueError(f"lqr_design: cost must be one of {', '.join(map(repr, LQR_COSTS))}, got {cost!r}")
    c_fixed = _check_damper(q, act, damper, damper_coefficient_N_s_per_m)
    w = weights or LQRWeights()
    Ac, Bu, g, states = corner_model(q, act, damper_lag)
    n0 = Ac.shape[0]
    has_fa = "F_a" in states
    scale = np.array([act.force_limit_N, act.damper_force_range_N])
    if rk4_substeps:
        Ad, Bd = rk4_map(Ac, Bu, dt_s, int(rk4_substeps))
    else:
        d = control.c2d(control.ss(Ac, Bu, np.eye(n0), np.zeros((n0, 2))), dt_s, method="zoh")
        Ad, Bd = np.asarray(d.A), np.asarray(d.B)
    m_s = q.secondary_mass_kg
    A4 = np.asarray(quarter_state_space(q).A)
    c_acc = np.zeros(n0)
    c_acc[:4] = A4[3]
    d_acc = np.array([-scale[0] / m_s, -scale[1] / m_s])
    if has_fa:  # the force on the body is the lag state, not the command
        c_acc[4] = -1.0 / m_s
        d_acc[0] = 0.0
    if "u_d" in states:  # likewise the damper's offset
        c_acc[states.index("u_d")] = -1.0 / m_s
        d_acc[1] = 0.0
    c_travel = np.zeros(n0)
    c_travel[[0, 2]] = [-1.0, 1.0]
    c_gap = np.zeros(n0)
    c_gap[0] = 1.0
    sx = np.sqrt(w.travel_weight) / w.travel_limit_m
    sh = np.sqrt(w.gap_weight) / w.gap_scale_m
    C = np.vstack([c_acc / w.acc_ref_m_s2, sx * c_travel, sh * c_gap])
    D = np.vstack([d_acc / w.acc_ref_m_s2, np.zeros(2), np.zeros(2)])
    r = np.diag([w.effort_weight, 0.0 if damper == "fixed" else w.damper_weight])
    A, B = Ad, Bd
    wk = None
    h = float(dt_s)
    e3 = np.zeros(n0)
    e3[3] = 1.0
    if cost == "reward":
        I = np.eye(n0)
        rows_x = [e3 @ (Ad - I) / h / w.acc_ref_m_s2, sx * c_travel @ Ad, sh * c_gap @ Ad]
        rows_u = [e3 @ Bd / h / w.acc_ref_m_s2, sx * c_travel @ Bd, sh * c_gap @ Bd]
        if has_fa:  # physical: the env penalises the realised (lagged) force at the end of the step
            e4 = np.zeros(n0)
            e4[4] = np.sqrt(w.effort_weight) / scale[0]
            rows_x.append(e4 @ Ad)
            rows_u.append(e4 @ Bd)
            r = np.diag([0.0, r[1, 1]])
        Cn, Dn = np.vstack(rows_x), np.vstack(rows_u)
        Q = Cn.T @ Cn
        N = Cn.T @ Dn
        R = Dn.T @ Dn + r
        R = R + 1e-12 * np.trace(R) * np.eye(2)  # keeps R > 0 when the damper is free (damper_weight = 0)
    elif cost == "wk":
        wk = wk_filter(h)
        Aw, Bw, Cw, Dw = wk
        nw = Aw.shape[0]
        c_a = e3 @ (Ad - np.eye(n0)) / h  # a_k+1 = c_a x_k + d_a u_k, the step-mean body acceleration
        d_a = e3 @ Bd / h
        A = np.block([[Ad, np.zeros((n0, nw))], [np.outer(Bw, c_a), Aw]])
        B = np.vstack([Bd, np.outer(Bw, d_a)])
        z = np.zeros(nw)
        rows_x = [np.concatenate([Dw * c_a, Cw]) / w.acc_ref_m_s2, np.concatenate([sx * c_travel @ Ad, z]),
                  np.concatenate([sh * c_gap @ Ad, z])]
        rows_u = [Dw * d_a / w.acc_ref_m_s2, sx * c_travel @ Bd, sh * c_gap @ Bd]
        Cn, Dn = np.vstack(rows_x), np.vstack(rows_u)
        Q = Cn.T @ Cn
        N = Cn.T @ Dn
        R = Dn.T @ Dn + r
        states = states + tuple(f"wk_{i}" for i in range(nw))
    elif cost == "sampled":
        Q = C.T @ C
        N = C.T @ D
        R = D.T @ D + r
    else:
        W = _interval_mean_weights(Ac, Bu, C, D, dt_s)
        Q = W[:n0, :n0]
        N = W[:n0, n0:]
        R = W[n0:, n0:] + r
    if damper == "fixed":
        # u = E v + F x: the actuator's input v is the LQR's, the damper's the fixed law
        n = A.shape[0]
        F = np.zeros((2, n))
        F[1, 3] = (c_fixed - q.secondary_damping_N_s_per_m) / scale[1]
        F[1, 1] = -F[1, 3]
        E = np.array([[1.0], [0.0]])
        Qr = Q + N @ F + F.T @ N.T + F.T @ R @ F
        Kr, P, ev = control.dlqr(A + B @ F, B @ E, 0.5 * (Qr + Qr.T), E.T @ R @ E, N @ E + F.T @ R @ E)
        K = E @ np.asarray(Kr) - F
    else:
        K, P, ev = control.dlqr(A, B, Q, R, N)
    tau_d = act.damper_time_constant_s
    return LQRDesign(states=states, A=A, B=B, Q=Q, R=R, N=N, K=np.asarray(K), P=np.asarray(P),
                     closed_loop_eigenvalues=np.asarray(ev), dt_s=h, input_scale_N=scale, weights=w, cost=cost,
                     damper=damper, damper_coefficient_N_s_per_m=c_fixed, n_measured=5 if has_fa else 4,
                     lag_decay=float(np.exp(-h / tau_d)) if "u_d" in states else 0.0, wk_filter=wk,
                     continuous_A=Ac, continuous_B=Bu, track_velocity_input=g)
