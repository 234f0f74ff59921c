"""The guideway-preview design model and its LQR (see :mod:`baselines.preview_control`, which describes the
model and the cost and re-exports every name here): :class:`PreviewWeights`,
:func:`digital_weighting_ss`, :func:`preview_corner_model` and :func:`preview_lqr_design`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg

from hyperloop_env.metrics import criteria
from hyperloop_env.model.params import ActuatorParams, QuarterParams
from hyperloop_env.model.physics import quarter_state_space
from .design import check_weights

__all__ = [
    "PreviewWeights",
    "PreviewModel",
    "PreviewLQRDesign",
    "DEFAULT_SOFT_DAMPING_N_S_PER_M",
    "digital_weighting_ss",
    "preview_corner_model",
    "preview_lqr_design",
]

#: the damper's coefficient c in the design model [N s/m] (2 c_min; see PreviewStateFeedback)
DEFAULT_SOFT_DAMPING_N_S_PER_M = 1.0e4


@dataclasses.dataclass(frozen=True)
class PreviewWeights:
    """Weights of the stage cost ``(y_Wk/a_ref)² + w_x (Δ/Δ_max)² + w_h (gap/h_scale)² + w_u a²``.

    ``y_Wk`` is the Wk-weighted body acceleration [m/s²], Δ the suspension travel [m], gap the
    gap deviation z_p − z_t [m] and ``a`` the actuator action (F_cmd / F_max). The defaults are
    :class:`PreviewLQR`'s (which reads a_ref, w_h and the limits from the env): w_x = 10 (as the
    default ``lqr``) and w_u = 0.2, chosen on training seeds 0–15 (docs/benchmarks.md, *Strong
    references*).
    """

    acc_ref_m_s2: float = 1.0
    travel_weight: float = 10.0
    travel_limit_m: float = 0.04
    gap_weight: float = 0.1
    gap_scale_m: float = 0.031
    effort_weight: float = 0.2

    def __post_init__(self):
        check_weights(self, positive=("acc_ref_m_s2", "travel_limit_m", "gap_scale_m", "effort_weight"))


def digital_weighting_ss(kind: str = "wk", fs_hz: float = 200.0):
    """The evaluator's digital weighting filter (:func:`criteria.weighting_sos`) as a state space.

    Returns ``(A, B, C, D)`` with ``w_k+1 = A w_k + B a_k``, ``y_k = C w_k + D a_k``: the
    second-order sections in series, each in the transposed direct form II of
    ``scipy.signal.sosfilt`` (so a zero state is ``sosfilt``'s default zero initial state).
    """
    sos = criteria.weighting_sos(kind, fs_hz)
    n = 2 * sos.shape[0]
    A = np.zeros((n, n))
    B = np.zeros(n)
    # the input to section s is y_(s-1) = c_in · w + d_in · a (the first: a itself)
    c_in, d_in = np.zeros(n), 1.0
    for s, (b0, b1, b2, a0, a1, a2) in enumerate(sos):
        b0, b1, b2, a1, a2 = b0 / a0, b1 / a0, b2 / a0, a1 / a0, a2 / a0
        i = 2 * s
        # out = b0 in + z0; z0' = b1 in − a1 out + z1; z1' = b2 in − a2 out
        c_out = b0 * c_in
        c_out[i] += 1.0
        d_out = b0 * d_in
        A[i] = b1 * c_in - a1 * c_out
        A[i, i + 1] += 1.0
        B[i] = b1 * d_in - a1 * d_out
        A[i + 1] = b2 * c_in - a2 * c_out
        B[i + 1] = b2 * d_in - a2 * d_out
        c_in, d_in = c_out, d_out
    return A, B, c_in, float(d_in)


@dataclasses.dataclass(frozen=True, eq=False)
class PreviewModel:
    """The discrete design model of one corner (see the module docstring).

    ``X_k+1 = A X_k + B a_k + G ω_k``; stage cost ``|C_z X_k + D_z a_k|²``. Blocks of X:
    ``x`` (``n_mech``), ``w`` (``n_filter``), ``d`` (``preview_steps``), at the slices
    ``mech``, ``filter``, ``preview``.
    """

    A: np.ndarray
    B: np.ndarray  # (n, 1)
    G: np.ndarray  # (n,) the unseen track increment
    C_z: np.ndarray
    D_z: np.ndarray  # (n_z, 1)
    mech_states: tuple
    n_filter: int
    preview_steps: int
    dt_s: float
    force_limit_N: float
    damping_N_s_per_m: float
    """c of the damper in the model (see :func:`preview_corner_model`)."""
    damper_lag: bool
    weights: PreviewWeights
    travel_row: np.ndarray  # the travel z_s − z_p as a row over X
    acc_row: np.ndarray  # the body acceleration a_k = acc_row·X + acc_input·a
    acc_input: float

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def n_mech(self) -> int:
        return len(self.mech_states)

    @property
    def mech(self) -> slice:
        return slice(0, self.n_mech)

    @property
    def filter(self) -> slice:
        return slice(self.n_mech, self.n_mech + self.n_filter)

    @property
    def preview(self) -> slice:
        return slice(self.n_mech + self.n_filter, self.n)

    @property
    def Q(self) -> np.ndarray:
        return self.C_z.T @ self.C_z

    @property
    def S(self) -> np.ndarray:
        return self.C_z.T @ self.D_z

    @property
    def R(self) -> np.ndarray:
        return self.D_z.T @ self.D_z

    def stage_cost(self, X, a) -> np.ndarray:
        """``|C_z X + D_z a|²`` for rows X (…, n) and actions a (…,) or (…, 1)."""
        X = np.asarray(X, float)
        a = np.asarray(a, float).reshape(X.shape[:-1] + (1,))
        z = X @ self.C_z.T + a @ self.D_z.T
        return np.sum(z * z, axis=-1)


def preview_corner_model(q: QuarterParams, act: ActuatorParams, dt_s: float, preview_steps: int,
                         weights: PreviewWeights | None = None,
                         damping_N_s_per_m: float = DEFAULT_SOFT_DAMPING_N_S_PER_M,
                         damper_lag: bool = False) -> PreviewModel:
    """The discrete preview model of one corner and its stage cost (module docstring).

    Parameters
    ----------
    q, act : the corner (the pod's corner carries m/2 of the body) and its actuators.
    dt_s : control step [s].
    preview_steps : N, the track heights ahead in the state (0: none).
    weights : the stage cost.
    damping_N_s_per_m : c, the damper's coefficient in the model [N s/m].
    damper_lag : False (default): the damper is the fixed ``c v``. True: it is
        ``b_s v + u_d``, its realised command ``u_d`` a state that follows the held command
        ``(c − b_s) v_k`` through the damper's lag (the ``"law"`` policy).
    """
    w = weights or PreviewWeights()
    N = int(preview_steps)
    if N < 0:
        raise ValueError(f"preview_steps must be >= 0, got {preview_steps!r}")
    if not (damping_N_s_per_m >= 0 and math.isfinite(damping_N_s_per_m)):
        raise ValueError(f"damping_N_s_per_m must be a finite number >= 0, got {damping_N_s_per_m!r}")
    h = float(dt_s)
    lin = quarter_state_space(q)
    A4, B4 = np.asarray(lin.A), np.asarray(lin.B)  # inputs [z_t, F_a, F_d]; the damper's b_s is in A4
    tau_a, tau_d = act.time_constant_s, act.damper_time_constant_s
    if not damper_lag:  # the damper as the fixed c v (its command's lag left to the controller)
        v4 = np.array([0.0, -1.0, 0.0, 1.0])
        A4 = A4 + np.outer(B4[:, 2], (damping_N_s_per_m - q.secondary_damping_N_s_per_m) * v4)
        tau_d = 0.0
    F_max = act.force_limit_N
    g = damping_N_s_per_m - q.secondary_damping_N_s_per_m if damper_lag else 0.0
    # continuous ξ = [x (4 + lags), F_cmd, u_cmd, r, s]: r the track relative to z_t(k), ṙ = s
    mech = ["gap_dev", "zdot_p", "z_s_minus_z_t", "zdot_s"]
    if tau_a > 0:
        mech.append("F_a")
    if tau_d > 0:
        mech.append("u_d")
    nm = len(mech)
    iF, iU, iR, iS = nm, nm + 1, nm + 2, nm + 3
    M = np.zeros((nm + 4, nm + 4))
    M[:4, :4] = A4
    M[:4, iR] = B4[:, 0]
    if tau_a > 0:
        ia = mech.index("F_a")
        M[:4, ia] = B4[:, 1]
        M[ia, ia] = -1.0 / tau_a
        M[ia, iF] = 1.0 / tau_a
    else:
        M[:4, iF] = B4[:, 1]
    if tau_d > 0:
        idm = mech.index("u_d")
        M[:4, idm] = B4[:, 2]
        M[idm, idm] = -1.0 / tau_d
        M[idm, iU] = 1.0 / tau_d
    else:
        M[:4, iU] = B4[:, 2]
    M[iR, iS] = 1.0
    E = scipy.linalg.expm(M * h)
    Phi = E[:nm, :nm]
    v_row = np.zeros(nm)
    v_row[3], v_row[1] = 1.0, -1.0
    Am = Phi + np.outer(E[:nm, iU], g * v_row)  # the damper law, held over the step
    Bm = E[:nm, iF] * F_max
    pos = np.zeros(nm)
    pos[[0, 2]] = 1.0
    Dm = E[:nm, iS] / h - pos  # x_k+1 from d_1 = z_t(k+1) − z_t(k) (slope d_1/h; new reference)

    Af, Bf, Cf, Df = digital_weighting_ss("wk", 1.0 / h)
    nf = Af.shape[0]
    e_vs = np.zeros(nm)
    e_vs[3] = 1.0
    acc_x = e_vs @ (Am - np.eye(nm)) / h  # a_k = (ż_s,k+1 − ż_s,k)/h
    acc_u = float(e_vs @ Bm) / h
    acc_d = float(e_vs @ Dm) / h

    n = nm + nf + N
    A = np.zeros((n, n))
    B = np.zeros((n, 1))
    G = np.zeros(n)
    mf = slice(nm, nm + nf)
    A[:nm, :nm] = Am
    B[:nm, 0] = Bm
    A[mf, :nm] = np.outer(Bf, acc_x)
    A[mf, mf] = Af
    B[mf, 0] = Bf * acc_u
    acc_row = np.zeros(n)
    acc_row[:nm] = acc_x
    if N > 0:
        j1 = nm + nf  # d_1
        A[:nm, j1] = Dm
        A[mf, j1] = Bf * acc_d
        acc_row[j1] = acc_d
        for i in range(N):
            if i + 1 < N:
                A[j1 + i, j1 + i + 1] += 1.0
            else:
                A[j1 + i, j1 + i] += 1.0
            A[j1 + i, j1] -= 1.0
        G[n - 1] = 1.0
    else:  # the increment over the step is the unknown ω (its direct term in the cost is a constant, left out)
        G[:nm] = Dm
        G[mf] = Bf * acc_d
    travel = np.zeros(n)
    travel[[0, 2]] = [-1.0, 1.0]
    gap = np.zeros(n)
    gap[0] = 1.0
    # stage cost outputs z = C_z X + D_z a
    sw = 1.0 / w.acc_ref_m_s2
    c_wk = np.zeros(n)
    c_wk[mf] = Cf
    c_wk += Df * acc_row
    rows = [sw * c_wk, math.sqrt(w.travel_weight) / w.travel_limit_m * travel,
            math.sqrt(w.gap_weight) / w.gap_scale_m * gap, np.zeros(n)]
    C_z = np.vstack(rows)
    D_z = np.array([[sw * Df * acc_u], [0.0], [0.0], [math.sqrt(w.effort_weight)]])
    return PreviewModel(A=A, B=B, G=G, C_z=C_z, D_z=D_z, mech_states=tuple(mech), n_filter=nf, preview_steps=N,
                        dt_s=h, force_limit_N=F_max, damping_N_s_per_m=float(damping_N_s_per_m),
                        damper_lag="u_d" in mech,
                        weights=w, travel_row=travel, acc_row=acc_row, acc_input=acc_u)


@dataclasses.dataclass(frozen=True, eq=False)
class PreviewLQRDesign:
    """The infinite-horizon LQR of a :class:`PreviewModel`: ``a = −K X``, cost-to-go ``Xᵀ P X``."""

    model: PreviewModel
    K: np.ndarray  # (1, n)
    P: np.ndarray
    closed_loop_eigenvalues: np.ndarray

    def average_cost(self, omega_std_m: float) -> float:
        """Average stage cost of the loop under the disturbance model, ``σ² Gᵀ P G`` (= trace(P W))."""
        G = self.model.G
        return float(omega_std_m**2 * G @ self.P @ G)


#: typical sizes of the design states (m, m/s, N, m/s² for the filter, m), to balance the Riccati solve
_STATE_SCALES = {"gap_dev": 1e-3, "zdot_p": 1e-2, "z_s_minus_z_t": 1e-3, "zdot_s": 1e-2, "F_a": 1e3, "u_d": 1e3}


def preview_lqr_design(model: PreviewModel) -> PreviewLQRDesign:
    """Solve the discrete Riccati equation of ``model`` once (``scipy.linalg.solve_discrete_are``).

    Solved in states scaled to their typical sizes (positions mm, forces kN; the QZ
    reordering of the unscaled problem fails for the ideal actuators' 50 kN input), then
    transformed back: ``P = T⁻¹ P̃ T⁻¹``, ``K = K̃ T⁻¹`` with ``X = T X̃``.
    """
    t = np.concatenate([[_STATE_SCALES[s] for s in model.mech_states], np.full(model.n_filter, 0.1),
                        np.full(model.preview_steps, 1e-3)])
    A = model.A * (1.0 / t)[:, None] * t  # T⁻¹ A T
    B = model.B / t[:, None]
    Q = model.Q * t[:, None] * t
    S = model.S * t[:, None]
    R = model.R
    P = scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)
    P = 0.5 * (P + P.T) / t[:, None] / t
    A, B, Q, S = model.A, model.B, model.Q, model.S
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)
    eig = np.linalg.eigvals(A - B @ K)
    if np.max(np.abs(eig)) >= 1.0:  # pragma: no cover - A is stable, so this would be a solver failure
        raise RuntimeError(f"preview LQR: closed loop not stable (|λ|max = {np.max(np.abs(eig)):.6f})")
    return PreviewLQRDesign(model=model, K=K, P=P, closed_loop_eigenvalues=eig)
