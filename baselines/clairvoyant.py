"""A clairvoyant bound: the least Wk any controller could reach knowing the whole track, as one sparse QP.

For one track realisation and one hardware point, :func:`clairvoyant` solves a single QP over the
whole episode (every control step at once, OSQP, sparse) on the linearised pod
(:func:`hyperloop_env.model.linear.pod_state_space`, the k_xz drag-pitch coupling included) with

* the actuator's force limit as a box on its command, ``|F_cmd| ≤ F_max``, and its first-order
  lag as a state (``Ḟ_a = (F_cmd − F_a)/τ``),
* the semi-active damper: its command ``|u_c| ≤ D`` (``damper_force_range_N``), its realised
  command ``u_d`` a state behind the damper's lag, and its dissipative set (below),
* the evaluator's digital Wk filter (:func:`baselines.preview_model.digital_weighting_ss`, the
  second-order sections :func:`hyperloop_env.metrics.criteria.weighting_sos` gives
  ``scipy.signal.sosfilt``) as augmented states, per corner, started from rest, so that the
  objective ``Σ_k Σ_corners y_Wk,k²`` is exactly 2T × (the evaluator's ``wk_rms_m_s2``)² of the
  model's mean-over-the-step body accelerations (the env's accelerometer),
* the episode-end limits the env enforces: ``|z_s − z_p| ≤`` the travel limit and the gap above
  ``min_gap_m``, at every step,

discretised exactly for the env's zero-order hold on the commands (matrix exponential; the lags
are exact for a held command, as in the env) with the guideway height first-order-held between
control steps (the env reads it continuously: part of the linearisation gap).

The damper's dissipative set is not convex: the force on the primary ``F_b = b_s v + u`` must lie
between ``c_min v`` and ``c_max v`` (v = ż_s − ż_p), a pair of sectors whose convex hull, once
the force range bounds them, is the whole strip ``|u| ≤ D``. Two convexifications, both
computed, are reported separately, and neither is passed off as the other:

``"relaxed"`` — the convex hull: the damper's offset force is any piecewise-constant
    ``|u_k| ≤ D``, applied at once (no lag, no passivity). Every force the real damper can
    apply lies in it, so its optimum is a **lower bound** on the Wk of every controller on the
    linear model (over commands held per control step): this is ``clairvoyant_bound``.
    It is loose (the "damper" becomes a second, larger active actuator).
``"sequential"`` — the sign of v at each step fixed from the previous iterate, which makes the
    set the linear constraints ``c_min v ≤ b_s v + u_d ≤ c_max v`` (sign-reversed where v < 0)
    on the lagged realised command, and the QPs iterated (a step the previous QP pinned to v = 0
    has its sign flipped, so a zero crossing can move; each QP's start is feasible for the next,
    so the objective never rises along a chain). A chain starts from the passive run's signs, and
    (``start_signs``) from others: :func:`signs_from_record` of a reference controller's rollout
    on the same track (the hardware study starts one from the reference with the lowest Wk
    there); the best chain is kept. Each iterate is a damper trajectory the real, lagged,
    dissipative damper can follow (at the control instants) — **feasible, not a bound**: an
    upper estimate of the clairvoyant optimum, the best Wk found with hindsight. The QPs also
    keep |θ| within 0.8 × the env's pitch limit (:data:`PITCH_MARGIN`; a 50 kN plan otherwise
    pitches the body past the env's 2°).

The true clairvoyant optimum on the linear model lies between the two. Both are a whole-episode
QP (no windows): at the default 5 s / 5 ms about 28 000 variables (the Wk outputs eliminated into
the cost).

Realising the plan on the nonlinear env
---------------------------------------
:func:`replay` plays the plan's (F_cmd, u_c) open loop. On the nonlinear pod with a large actuator
it drifts (2 s of seed 8,500,000 at 50 kN / 30 Hz: QP 0.101 m/s², open-loop replay 0.362). The
hindsight controller (:func:`hindsight_controller`, what the hardware study's ``clairvoyant`` row
and the benchmark's ``--bound`` report) closes the loop: :func:`replay_closed_loop` plays
``a = a_plan − K (X − X_plan)`` on the actuators (the dampers keep the planned commands), with X
the model's state formed from the env's exact-state observation (``observe="state"``: the body
corners give z_c and θ, the dampers' lag is replayed on the commands sent, the Wk filter runs on
the observed body accelerations as the evaluator's) and K a discrete LQR gain of the same model
(:func:`tracking_gain`: the Wk of the deviation, its travel, the actuator effort); the best of a
few gains (:data:`REPLAY_GAINS`, the open loop among them) on the realised Wk is kept, all being
one controller family chosen with hindsight like the plan. Same track, 50 kN / 30 Hz: 0.210
closed loop (the lqg-started chain, travel weight 100) against lqg 0.267, preview_lqr 0.347 and
mpc 0.343; at 2.5 kN / 30 Hz, where the plan saturates the actuator and feedback has no room, the
open loop stays best (0.760 against the QP's 0.714 and mpc 0.781).

:func:`episode_clairvoyant` is the benchmark's ``--bound`` (registered in
:mod:`hyperloop_env.plugins` by :func:`register`): the hindsight controller of one evaluated episode
(starts: passive and ``preview_lqr``'s signs), cached on disk; about 28 s of one core per 5 s episode
at the default hardware.

As measured, the relaxed bound is nearly vacuous: with the hull's lag-free ±D "damper" beside the
actuator the whole track can be cancelled, and its optimum falls towards 0 as OSQP's tolerance
tightens (2 s of seed 8,500,000 at 50 kN / 200 Hz: 0.071, 0.030, 0.0031 m/s² at eps 1e-3, 1e-4,
1e-5). It is a valid lower bound, and a useless one: what knowing the track is worth with real
hardware is measured by the sequential iterate, not by it. Its returned actions simulated on the
model (``wk_rms_m_s2``) drift from the QP's own states over a long horizon at OSQP's tolerance
(1 s of seed 8,700,000 at 50 kN / 200 Hz: 0.21 m/s² at eps 1e-4, where OSQP's objective,
``objective_wk_rms_m_s2``, is below the sequential plan's 0.017); the bound is the objective, up to
the tolerance on the dynamics. A tighter convex relaxation of the damper's sector (an
S-lemma/SDP one) is not attempted here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from hyperloop_env.model.linear import pod_state_space
from hyperloop_env.model.params import ActuatorParams, VehicleParams

from .preview_model import digital_weighting_ss

__all__ = ["ClairvoyantModel", "ClairvoyantResult", "clairvoyant_model", "clairvoyant", "episode_track",
           "replay", "clairvoyant_for_env", "tracking_gain", "replay_closed_loop", "signs_from_record",
           "hindsight_replay", "hindsight_controller", "REPLAY_GAINS"]

# mechanical states of the model: pod_state_space's 8, then the actuator forces and the dampers' realised commands
_MECH = ("z_c", "zdot_c", "theta", "thetadot", "z_pf", "zdot_pf", "z_pr", "zdot_pr", "F_af", "F_ar", "u_df", "u_dr")


@dataclasses.dataclass(frozen=True, eq=False)
class ClairvoyantModel:
    """The discrete augmented pod: ``X_k+1 = A X_k + B a_k + E d_k``, ``y_k = C_y X_k + D_y a_k + E_y d_k``.

    ``X`` = the 12 states of ``_MECH`` then each corner's Wk filter; ``a_k`` = [actuator front,
    damper front, actuator rear, damper rear] in the env's action units ([-1, 1]); ``d_k`` =
    [z_t front, z_t rear at step k, their increments to step k+1] [m]; ``y_k`` the two corners'
    Wk-weighted accelerations [m/s²]. ``v_rows`` give the corners' ż_s − ż_p, ``travel_rows``
    z_s − z_p and ``gap_rows`` z_p (the gap deviation is z_p − z_t) as rows over X.
    """

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    C_y: np.ndarray
    D_y: np.ndarray
    E_y: np.ndarray
    v_rows: np.ndarray
    travel_rows: np.ndarray
    gap_rows: np.ndarray
    ud_index: tuple
    damper_lag: bool
    dt_s: float
    force_limit_N: float
    damper_range_N: float
    b_s: float
    c_min: float
    c_max: float

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def simulate(self, actions: np.ndarray, d: np.ndarray):
        """States (T+1, n) and Wk outputs (T, 2) of ``actions`` (T, 4) on the track inputs ``d`` (T, 4)."""
        T = actions.shape[0]
        X = np.zeros((T + 1, self.n))
        Y = np.zeros((T, 2))
        for k in range(T):
            Y[k] = self.C_y @ X[k] + self.D_y @ actions[k] + self.E_y @ d[k]
            X[k + 1] = self.A @ X[k] + self.B @ actions[k] + self.E @ d[k]
        return X, Y


def clairvoyant_model(vehicle: VehicleParams | None = None, actuators: ActuatorParams | None = None,
                      dt_s: float = 0.005, damper_lag: bool = True) -> ClairvoyantModel:
    """The discrete model of the module docstring; ``damper_lag=False`` is the relaxed damper (no lag:
    the damper's offset force is the held command itself)."""
    v = vehicle or VehicleParams()
    act = actuators or ActuatorParams()
    if act.mode != "physical":
        raise ValueError("clairvoyant: the bound is for physical actuators (force limit, lags, dissipative damper)")
    q = v.corner_params
    lin = pod_state_space(v)
    A8, B8 = np.asarray(lin.A), np.asarray(lin.B)  # inputs [z_tf, z_tr, F_af, F_ar, F_df, F_dr]
    tau, taud = act.time_constant_s, act.damper_time_constant_s
    F_max, D = act.force_limit_N, act.damper_force_range_N
    # continuous ξ = [x8, F_a (2), u_d (2), F_cmd (2), u_c (2), z_t (2), ż_t (2)]; commands and slopes held
    nm = 12
    N = nm + 8
    M = np.zeros((N, N))
    M[:8, :8] = A8
    M[:8, 8:10] = B8[:, 2:4]
    M[8:10, 8:10] = -np.eye(2) / tau
    M[8:10, 12:14] = np.eye(2) / tau
    if damper_lag:
        M[:8, 10:12] = B8[:, 4:6]
        M[10:12, 10:12] = -np.eye(2) / taud
        M[10:12, 14:16] = np.eye(2) / taud
    else:  # the relaxed damper: its force is the held command (u_d stays 0)
        M[:8, 14:16] = B8[:, 4:6]
    M[:8, 16:18] = B8[:, 0:2]
    M[16:18, 18:20] = np.eye(2)
    h = float(dt_s)
    Ex = scipy.linalg.expm(M * h)
    Phi = Ex[:nm, :nm]
    Bu = np.zeros((nm, 4))
    Bu[:, 0] = Ex[:nm, 12] * F_max
    Bu[:, 2] = Ex[:nm, 13] * F_max
    Bu[:, 1] = Ex[:nm, 14] * D
    Bu[:, 3] = Ex[:nm, 15] * D
    Ed = np.zeros((nm, 4))
    Ed[:, 0:2] = Ex[:nm, 16:18]
    Ed[:, 2:4] = Ex[:nm, 18:20] / h  # slope = increment / h
    # the corners' body velocity ż_s = ż_c ± (L/2) θ̇ and mean acceleration over the step
    L2 = 0.5 * v.spacing_m
    vs_rows = np.zeros((2, nm))
    vs_rows[:, 1] = 1.0
    vs_rows[0, 3], vs_rows[1, 3] = L2, -L2
    acc_x = vs_rows @ (Phi - np.eye(nm)) / h
    acc_u = vs_rows @ Bu / h
    acc_d = vs_rows @ Ed / h
    Af, Bf, Cf, Df = digital_weighting_ss("wk", 1.0 / h)
    nf = Af.shape[0]
    n = nm + 2 * nf
    A = np.zeros((n, n))
    B = np.zeros((n, 4))
    E = np.zeros((n, 4))
    A[:nm, :nm] = Phi
    B[:nm] = Bu
    E[:nm] = Ed
    C_y = np.zeros((2, n))
    D_y = np.zeros((2, 4))
    E_y = np.zeros((2, 4))
    for c in range(2):
        f = slice(nm + c * nf, nm + (c + 1) * nf)
        A[f, :nm] = np.outer(Bf, acc_x[c])
        A[f, f] = Af
        B[f] = np.outer(Bf, acc_u[c])
        E[f] = np.outer(Bf, acc_d[c])
        C_y[c, f] = Cf
        C_y[c, :nm] += Df * acc_x[c]
        D_y[c] = Df * acc_u[c]
        E_y[c] = Df * acc_d[c]
    v_rows = np.zeros((2, n))
    travel = np.zeros((2, n))
    gap = np.zeros((2, n))
    for c, sgn in enumerate((1.0, -1.0)):
        ip = 4 + 2 * c
        v_rows[c, 1], v_rows[c, 3], v_rows[c, ip + 1] = 1.0, sgn * L2, -1.0
        travel[c, 0], travel[c, 2], travel[c, ip] = 1.0, sgn * L2, -1.0
        gap[c, ip] = 1.0
    return ClairvoyantModel(A=A, B=B, E=E, C_y=C_y, D_y=D_y, E_y=E_y, v_rows=v_rows, travel_rows=travel,
                            gap_rows=gap, ud_index=(10, 11), damper_lag=bool(damper_lag), dt_s=h,
                            force_limit_N=F_max, damper_range_N=D, b_s=q.secondary_damping_N_s_per_m,
                            c_min=act.damper_min_N_s_per_m, c_max=act.damper_max_N_s_per_m)


@dataclasses.dataclass
class ClairvoyantResult:
    """One QP solution: ``actions`` (T, 4) in the env's units, the model's states (T+1, n) and Wk outputs
    (T, 2); ``wk_rms_m_s2`` the evaluator's Wk of the model's accelerations; ``mode``; ``iterations``
    (QPs solved) and ``history`` (the Wk after each); ``status`` OSQP's last status; ``start`` the sign pattern
    the chain began from ("passive" or a name of ``start_signs``) and ``by_start`` every start's result
    (sequential); ``objective_wk_rms_m_s2`` (relaxed) the Wk of OSQP's own objective value, up to its tolerance on
    the dynamics' equalities (the returned actions simulated on the model, ``wk_rms_m_s2``, drift from the QP's
    states over a long horizon: at 50 kN / 200 Hz on 1 s, 0.21 m/s² simulated at eps 1e-4)."""

    mode: str
    actions: np.ndarray
    states: np.ndarray
    wk_outputs: np.ndarray
    wk_rms_m_s2: float
    iterations: int
    history: list
    status: str
    start: str = "passive"
    by_start: dict | None = None
    objective_wk_rms_m_s2: float = math.nan



def _track_inputs(heights: np.ndarray) -> np.ndarray:
    """``d_k`` (T, 4) from the corners' heights at the control instants, (T+1, 2)."""
    return np.hstack([heights[:-1], np.diff(heights, axis=0)])


class _EpisodeQP:
    """The whole-episode QP of one track, built once; :meth:`solve` for a sign pattern of v (or none).

    Variables ``[X̃_1..X̃_T, a_0..a_T-1, y_0..y_T-1]`` with ``X = S X̃``: S holds each state's r.m.s. on the
    passive run (the forces' 30 % of their range), and every row is written in the scaled states, so
    that OSQP sees rows of comparable size. Between sign patterns only the band rows' values change:
    the solver is updated in place and warm-started from the last solution.
    """

    #: OSQP settings beyond the tolerances: rho = 10 (at the default 0.1 the 400-step relaxed QP did not converge
    #: in 20 000 iterations; at 10 it took 3 525, on the same track)
    SETTINGS: dict = {"rho": 10.0}
    #: the cost on the states and commands themselves (no output variables): on the 400-step relaxed QP at 50 kN /
    #: 200 Hz it converged (31 s) where the form with the outputs as variables stopped at 20 000 iterations
    ELIMINATE_OUTPUTS = True

    def __init__(self, model: ClairvoyantModel, d: np.ndarray, travel_limit_m, gap_floor_m, eps, max_iter,
                 banded: bool, actuator_bound: float = 1.0, pitch_limit_rad: float | None = None):
        import osqp

        self.model, self.d, self.banded = model, d, banded
        T = d.shape[0]
        n, m = model.n, 4
        self.T, self.n, self.m = T, n, m
        Xp, _ = model.simulate(np.zeros((T, m)), d)
        scale = np.sqrt(np.mean(Xp[1:] ** 2, axis=0))
        scale[8:10] = 0.3 * model.force_limit_N
        scale[10:12] = 0.3 * model.damper_range_N
        scale = np.maximum(scale, 1e-9 * np.max(np.abs(scale[:8])) + 1e-300)
        self.scale = scale
        nx, nu, ny = T * n, T * m, T * 2
        self.nx, self.nu, self.ny = nx, nu, ny
        Si = 1.0 / scale
        # dynamics: X̃_k+1 − S⁻¹ A S X̃_k − S⁻¹ B a_k = S⁻¹ E d_k   (X_0 = 0)
        A_s = sp.csr_matrix(model.A * scale[None, :] * Si[:, None])
        Id = sp.eye(T, format="csr")
        sub = sp.eye(T, k=-1, format="csr")
        dyn_x = sp.eye(nx, format="csr") - sp.kron(sub, A_s)
        dyn_u = -sp.kron(Id, sp.csr_matrix(model.B * Si[:, None]))
        rhs_dyn = (d @ (model.E * Si[:, None]).T).reshape(-1)
        # outputs: y_k − C_y S X̃_k − D_y a_k = E_y d_k, with X̃_0 = 0 (the row for k = 0 has no state term)
        out_x = -sp.kron(sub, sp.csr_matrix(model.C_y * scale[None, :]))
        out_u = -sp.kron(Id, sp.csr_matrix(model.D_y))
        rhs_out = (d @ model.E_y.T).reshape(-1)
        if self.ELIMINATE_OUTPUTS:  # the cost |M z + E_y d|² on the states and commands themselves
            ny = self.ny = 0
            Mo = sp.hstack([-out_x, -out_u], format="csr")
            P = 2.0 * (Mo.T @ Mo)
            q = 2.0 * (Mo.T @ rhs_out)
            self.const = float(rhs_out @ rhs_out)  # the cost is OSQP's ½zᵀPz + qᵀz plus this
            rows = [sp.hstack([dyn_x, dyn_u])]
            lo, up = [rhs_dyn], [rhs_dyn]
        else:
            rows = [sp.hstack([dyn_x, dyn_u, sp.csr_matrix((nx, ny))]), sp.hstack([out_x, out_u, sp.eye(ny)])]
            lo, up = [rhs_dyn, rhs_out], [rhs_dyn, rhs_out]
            self.const = 0.0
            P = sp.block_diag([sp.csc_matrix((nx + nu, nx + nu)), 2.0 * sp.eye(ny)], format="csc")
            q = np.zeros(nx + nu + ny)
        rows.append(sp.hstack([sp.csr_matrix((nu, nx)), sp.eye(nu), sp.csr_matrix((nu, ny))]))  # |a| <= 1
        box = np.tile([actuator_bound, 1.0, actuator_bound, 1.0], T)  # the actuators' commands within the bound
        lo.append(-box)
        up.append(box)
        if travel_limit_m is not None and math.isfinite(travel_limit_m):  # at X_1..X_T, rows in mm
            R = sp.kron(Id, sp.csr_matrix(1e3 * model.travel_rows * scale[None, :]))
            rows.append(sp.hstack([R, sp.csr_matrix((2 * T, nu + ny))]))
            lo.append(np.full(2 * T, -1e3 * travel_limit_m))
            up.append(np.full(2 * T, 1e3 * travel_limit_m))
        if pitch_limit_rad is not None and math.isfinite(pitch_limit_rad):  # |θ| at X_1..X_T, rows in mrad
            e_th = np.zeros((1, n))
            e_th[0, 2] = 1e3
            R = sp.kron(Id, sp.csr_matrix(e_th * scale[None, :]))
            rows.append(sp.hstack([R, sp.csr_matrix((T, nu + ny))]))
            lo.append(np.full(T, -1e3 * pitch_limit_rad))
            up.append(np.full(T, 1e3 * pitch_limit_rad))
        if gap_floor_m is not None:  # z_p − z_t ≥ floor at the step's end (z_t at k+1)
            R = sp.kron(Id, sp.csr_matrix(1e3 * model.gap_rows * scale[None, :]))
            rows.append(sp.hstack([R, sp.csr_matrix((2 * T, nu + ny))]))
            lo.append(1e3 * (d[:, 0:2] + d[:, 2:4] + gap_floor_m).reshape(-1))
            up.append(np.full(2 * T, np.inf))
        self._fixed = rows
        if banded:
            band = self._band_rows(np.ones((T, 2)))
            rows = rows + [band]
            lo.append(np.zeros(band.shape[0]))
            up.append(np.full(band.shape[0], np.inf))
        A = sp.vstack(rows, format="csc")
        self.l, self.u = np.concatenate(lo), np.concatenate(up)
        self.solver = osqp.OSQP()
        self.solver.setup(P=sp.triu(P, format="csc"), q=q, A=A, l=self.l, u=self.u, verbose=False, eps_abs=eps,
                          eps_rel=eps, max_iter=max_iter, polishing=True, adaptive_rho=True, **self.SETTINGS)
        self._nnz = A.nnz

    def _band_rows(self, signs):
        """s (c_max − b_s) v − s u_d ≥ 0 and s u_d − s (c_min − b_s) v ≥ 0 per corner at X_1..X_T (kN)."""
        model, n = self.model, self.n
        Rs = []
        for c in range(2):
            e_u = np.zeros(n)
            e_u[model.ud_index[c]] = 1.0
            for r in (((model.c_max - model.b_s) * model.v_rows[c] - e_u), (e_u - (model.c_min - model.b_s)
                                                                             * model.v_rows[c])):
                Rs.append(sp.kron(sp.diags(signs[:, c]), sp.csr_matrix((r * self.scale * 1e-3)[None, :])))
        R = sp.vstack(Rs)
        return sp.hstack([R, sp.csr_matrix((R.shape[0], self.nu + self.ny))])

    def solve(self, signs=None):
        """(actions (T, 4) or None, OSQP's status) for ``signs`` (T, 2) of v at X_1..X_T (banded QPs only)."""
        if self.banded:
            A = sp.vstack(self._fixed + [self._band_rows(signs)], format="csc")
            if A.nnz != self._nnz:  # pragma: no cover - the pattern does not depend on the signs
                raise RuntimeError("clairvoyant: the band rows changed their sparsity")
            self.solver.update(Ax=A.data)
        r = self.solver.solve(raise_error=False)
        status = str(r.info.status)
        obj = getattr(r.info, "obj_val", math.nan)
        self.last_objective_wk = math.sqrt(max(obj + self.const, 0.0) / (2 * self.T)) if math.isfinite(obj) else math.nan
        if r.x is None or not np.all(np.isfinite(r.x)):
            return None, status
        self.solver.warm_start(x=r.x, y=r.y)
        return np.clip(r.x[self.nx:self.nx + self.nu].reshape(self.T, self.m), -1.0, 1.0), status


def _v_of(model: ClairvoyantModel, X: np.ndarray) -> np.ndarray:
    return X[1:] @ model.v_rows.T  # (T, 2): ż_s − ż_p at X_1..X_T


def clairvoyant(heights_m: np.ndarray, vehicle: VehicleParams | None = None, actuators: ActuatorParams | None = None,
                dt_s: float = 0.005, mode: str = "sequential", iterations: int = 6, travel_limit_m: float = 0.04,
                gap_floor_m: float | None = None, eps: float = 1e-4, max_iter: int = 40000,
                rtol: float = 1e-3, start_signs=None, actuator_bound: float = 1.0,
                pitch_limit_rad: float | None = None) -> ClairvoyantResult:
    """The clairvoyant QP (module docstring) on the corners' guideway heights.

    Parameters
    ----------
    heights_m : (T+1, 2) guideway height under the front and rear corner at the control instants 0…T.
    mode : "relaxed" (the lower bound) or "sequential" (a feasible dissipative damper; iterated QPs).
    iterations : the most QPs of "sequential" (it stops earlier once the Wk improves by less than rtol).
    travel_limit_m : |z_s − z_p| bound (the env's episode-end limit); None for none.
    gap_floor_m : gap deviation z_p − z_t floor (min_gap_m − h0, negative), or None.
    start_signs : more starts for "sequential": ``[(name, signs (T, 2) of v at X_1..X_T)]``, e.g.
        :func:`signs_from_record` of a reference controller's rollout on the same track. Each start runs its own
        chain of QPs (up to ``iterations``); the passive run's signs are always the first start. The result is the
        best chain's (``start`` names it; ``by_start`` holds every chain's result).
    pitch_limit_rad : |θ| bound (the env ends an episode at ``max_pitch_rad``, 2°; a plan with a large actuator
        otherwise pitches the body past it), or None for none.
    actuator_bound : the QP's bound on the actuators' commands, ``|a| ≤ actuator_bound`` (1: the force limit):
        below 1 it leaves the closed-loop replay (:func:`replay_closed_loop`) room to correct the plan.
    """
    if mode not in ("relaxed", "sequential"):
        raise ValueError(f"clairvoyant: mode must be 'relaxed' or 'sequential', got {mode!r}")
    heights_m = np.asarray(heights_m, dtype=float)
    if heights_m.ndim != 2 or heights_m.shape[1] != 2 or heights_m.shape[0] < 2:
        raise ValueError(f"clairvoyant: heights_m must be (T+1, 2) with T >= 1, got {heights_m.shape}")
    model = clairvoyant_model(vehicle, actuators, dt_s, damper_lag=(mode == "sequential"))
    d = _track_inputs(heights_m)

    def wk_of(Y):
        return float(np.sqrt(np.mean(Y**2)))

    if not (0.0 < actuator_bound <= 1.0):
        raise ValueError(f"clairvoyant: actuator_bound must be in (0, 1], got {actuator_bound!r}")
    qp = _EpisodeQP(model, d, travel_limit_m, gap_floor_m, eps, max_iter, banded=(mode == "sequential"),
                    actuator_bound=float(actuator_bound), pitch_limit_rad=pitch_limit_rad)
    if mode == "relaxed":
        a, status = qp.solve()
        if a is None:
            raise RuntimeError(f"clairvoyant: the relaxed QP failed ({status})")
        X, Y = model.simulate(a, d)
        return ClairvoyantResult("relaxed", a, X, Y, wk_of(Y), 1, [wk_of(Y)], status,
                                 objective_wk_rms_m_s2=qp.last_objective_wk)
    runs = {}
    starts = [("passive", None)] + list(start_signs or [])
    for name, signs0 in starts:
        runs[name] = _sequential_run(model, qp, d, iterations, rtol, signs0)
    best_name = min(runs, key=lambda k: runs[k].wk_rms_m_s2)
    out = runs[best_name]
    return dataclasses.replace(out, start=best_name, by_start=runs)


def _sequential_run(model, qp, d, iterations, rtol, signs0) -> ClairvoyantResult:
    """One chain of sign-fixed QPs from ``signs0`` (T, 2) of v, or from the passive run's signs (None)."""
    T = d.shape[0]

    def wk_of(Y):
        return float(np.sqrt(np.mean(Y**2)))

    best_a = np.zeros((T, 4))  # the passive run: feasible for its own signs
    X, Y = model.simulate(best_a, d)
    best = wk_of(Y)
    history = [best]
    if signs0 is None:
        v = _v_of(model, X)
        signs = np.where(v >= 0, 1.0, -1.0)
    else:
        signs = np.where(np.asarray(signs0, dtype=float).reshape(T, 2) >= 0, 1.0, -1.0)
        best = math.inf  # the passive run is not feasible for another start's signs: it is no candidate here
        history = []
    status = "passive"
    used = 0
    for _ in range(int(iterations)):
        a, status = qp.solve(signs)
        used += 1
        if a is None:
            break
        Xa, Ya = model.simulate(a, d)
        wk = wk_of(Ya)
        history.append(wk)
        improved = wk < best * (1 - rtol)
        if wk < best:
            best, best_a, X, Y = wk, a, Xa, Ya
        if not improved:
            break
        v = _v_of(model, Xa)
        vscale = max(float(np.max(np.abs(v))), 1e-12)
        pinned = np.abs(v) <= 1e-6 * vscale
        signs = np.where(pinned, -signs, np.where(v >= 0, 1.0, -1.0))
    if not math.isfinite(best):  # no QP of this start solved: the passive run stands in for it
        X, Y = model.simulate(best_a, d)
        best = wk_of(Y)
    return ClairvoyantResult("sequential", best_a, X, Y, best, used, history, status)


def episode_track(env_id: str, env_kwargs: dict | None, scenario: str, seed: int):
    """The guideway heights (T+1, 2) under the corners of episode ``seed`` (the env's own track) and the env's
    settings: (heights, vehicle, actuators, dt, travel limit, gap floor)."""
    import gymnasium as gym

    kw = dict(env_kwargs or {})
    kw["scenario"] = scenario
    env = gym.make(env_id, **kw)
    try:
        env.reset(seed=int(seed))
        core = env.unwrapped.core
        if core.n_corners != 2:
            raise ValueError("clairvoyant: the bound is for the pod (two corners)")
        track = core.tracks[0]
        T = core.episode_steps(env.spec.max_episode_steps if env.spec is not None else None)
        dt = core.control_dt_s
        t = dt * np.arange(T + 1)
        x = core.speed0 * t  # the speed loop holds V (the surge error is micrometres)
        L2 = 0.5 * core.vehicle.spacing_m
        heights = np.stack([track.elevation(x + L2), track.elevation(x - L2)], axis=1)
        h0 = core.vehicle.corner_params.equilibrium_gap_m
        return heights, core.vehicle, core.actuators, dt, core.task.travel_limit_m, core.task.min_gap_m - h0
    finally:
        env.close()


#: the share of the env's pitch limit the hindsight controller's QPs may use (the rest is the replay's margin)
PITCH_MARGIN = 0.8


def pitch_limit(env_id: str, env_kwargs: dict | None) -> float:
    """The env's episode-end pitch limit ``max_pitch_rad`` [rad]."""
    import gymnasium as gym

    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        return float(env.unwrapped.core.task.max_pitch_rad)
    finally:
        env.close()


class _Replay:
    """A policy that plays a fixed action sequence (open loop)."""

    observe = None
    env_overrides = None

    def __init__(self, actions):
        self.actions = np.asarray(actions, dtype=np.float32)
        self.k = 0

    def reset(self):
        self.k = 0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        n = np.asarray(obs).shape[0]
        a = self.actions[min(self.k, len(self.actions) - 1)]
        self.k += 1
        return np.broadcast_to(a, (n, 4)).copy(), None


def replay(actions: np.ndarray, env_id: str, env_kwargs: dict | None, scenario: str, seed: int, name: str):
    """The evaluator's metrics of ``actions`` played open loop on the nonlinear env (episode ``seed``)."""
    from hyperloop_env.metrics.evaluation import episode_metrics, rollout

    recs = rollout(_Replay(actions), env_id, env_kwargs, scenario, [int(seed)], name=name)
    return episode_metrics(recs[0])


def tracking_gain(model: ClairvoyantModel, effort_weight: float = 1e-2, travel_weight: float = 0.1,
                  travel_limit_m: float = 0.04) -> np.ndarray:
    """The deviation feedback of :func:`replay_closed_loop`: a discrete LQR gain K (2, n) on the actuators.

    On the clairvoyant's own model (:class:`ClairvoyantModel`: the 12 mechanical states and the two corners' Wk
    filter states) with the actuator commands as the inputs (the dampers keep their planned commands: a feedback
    through the dissipative band would be clipped where the deviation changes the sign of v), and the cost per
    step ``|y_Wk|² + travel_weight Σ (Δ/Δ_max)² + effort_weight |a|²`` (``y_Wk = C_y X + D_y a``, the Wk of the
    deviation; a the actuator actions in [-1, 1] units). ``scipy.linalg.solve_discrete_are`` with the cross term
    of the output's feedthrough. The deviation law is ``a = −K (X − X_plan)``.
    """
    cols = [0, 2]
    A, B = model.A, model.B[:, cols]
    Cy, Dy = model.C_y, model.D_y[:, cols]
    Ct = math.sqrt(travel_weight) * model.travel_rows / travel_limit_m
    Q = Cy.T @ Cy + Ct.T @ Ct
    S = Cy.T @ Dy
    R = Dy.T @ Dy + effort_weight * np.eye(2)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)
    return np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)


class _TrackingReplay:
    """A policy that plays the plan's actions plus an LQR feedback on the deviation from the planned states.

    ``observe="state"``: per corner (z_p, ż_p, z_s, ż_s, z_t, F_a) give the model's mechanical states exactly
    (z_c, θ from the two body corners; the pod is linear in θ at the corners); the dampers' realised commands u_d
    are the lag replayed on the commands sent (the env integrates the lag exactly), and the Wk filter states are
    the filter run on the observed body accelerations ``(ż_s,k − ż_s,k−1)/h`` (the evaluator's signal), as
    :class:`baselines.preview_control.PreviewStateFeedback` forms them. The plan's states (the QP's model states)
    are the reference: ``a = a_plan − K (X − X_plan)``, clipped to [-1, 1].
    """

    observe = "state"
    env_overrides = None

    def __init__(self, plan_actions, plan_states, model: ClairvoyantModel, K, spacing_m: float,
                 damper_time_constant_s: float, compensate: bool = False):
        self.compensate = bool(compensate)
        self.actions = np.asarray(plan_actions, dtype=float)
        self.states = np.asarray(plan_states, dtype=float)
        self.model, self.K = model, np.asarray(K, dtype=float)
        self.L2 = 0.5 * float(spacing_m)
        Af, Bf, _, _ = digital_weighting_ss("wk", 1.0 / model.dt_s)
        self._Af, self._Bf, self._nf = Af, np.asarray(Bf).reshape(-1), Af.shape[0]
        self._decay = math.exp(-model.dt_s / damper_time_constant_s) if damper_time_constant_s > 0 else 0.0
        self.reset()

    def reset(self):
        self.k = 0
        self._w = np.zeros((2, self._nf))
        self._vs_prev = np.zeros(2)
        self._ud = np.zeros(2)

    def state_of(self, o: np.ndarray) -> np.ndarray:
        """The model's state X (n,) from one state observation (advances the Wk filter by the last step)."""
        m, L2 = self.model, self.L2
        zs = np.array([o[2], o[8]])
        vs = np.array([o[3], o[9]])
        acc = (vs - self._vs_prev) / m.dt_s
        self._w = self._w @ self._Af.T + acc[:, None] * self._Bf[None, :]
        self._vs_prev = vs
        X = np.zeros(m.n)
        X[0], X[2] = 0.5 * (zs[0] + zs[1]), (zs[0] - zs[1]) / (2 * L2)
        X[1], X[3] = 0.5 * (vs[0] + vs[1]), (vs[0] - vs[1]) / (2 * L2)
        X[4], X[5], X[6], X[7] = o[0], o[1], o[6], o[7]
        X[8], X[9] = o[5], o[11]
        X[10], X[11] = self._ud
        X[12:12 + 2 * self._nf] = self._w.reshape(-1)
        return X

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(obs, dtype=float).reshape(-1, np.asarray(obs).shape[-1])
        if obs.shape[0] != 1:
            raise ValueError("clairvoyant: the tracking replay plays one episode (one env)")
        k = min(self.k, len(self.actions) - 1)
        X = self.state_of(obs[0])
        a = self.actions[k].copy()
        dX = X - self.states[k]
        a[[0, 2]] -= self.K @ dX
        if self.compensate:
            # the damper's force now against the plan's: where the deviation moves v, the band clips the planned
            # command (a sign change of v flips what the damper can give); the actuator, between the same two
            # points, makes up the difference (through its lag)
            m = self.model
            v, v_p = m.v_rows @ X, m.v_rows @ self.states[k]
            ud, ud_p = X[list(m.ud_index)], self.states[k][list(m.ud_index)]
            F = np.clip(m.b_s * v + ud, np.minimum(m.c_min * v, m.c_max * v), np.maximum(m.c_min * v, m.c_max * v))
            F_p = m.b_s * v_p + ud_p
            a[[0, 2]] += (F - F_p) / m.force_limit_N
        a = np.clip(a, -1.0, 1.0)
        u_c = a[[1, 3]] * self.model.damper_range_N
        self._ud = u_c + (self._ud - u_c) * self._decay
        self.k += 1
        return a[None, :].astype(np.float32), None


def replay_closed_loop(result: ClairvoyantResult, model: ClairvoyantModel, env_id: str, env_kwargs: dict | None,
                       scenario: str, seed: int, name: str, spacing_m: float, damper_time_constant_s: float,
                       K: np.ndarray | None = None, compensate: bool = False):
    """The evaluator's metrics of the plan of ``result`` realised on the nonlinear env with the deviation feedback
    of :func:`tracking_gain` (``K``; default its defaults) on the exact state: a controller that knows the track
    (the plan) and closes the loop on the pod it drives. ``compensate``: the actuator also makes up the damper's
    force against the plan's at the measured state (the band clips the planned command where v deviates; an
    option, mixed as measured). Returns (metrics, record)."""
    from hyperloop_env.metrics.evaluation import episode_metrics, rollout

    if K is None:
        K = tracking_gain(model)
    pol = _TrackingReplay(result.actions, result.states, model, K, spacing_m, damper_time_constant_s, compensate)
    rec = rollout(pol, env_id, env_kwargs, scenario, [int(seed)], name=name)[0]
    return episode_metrics(rec), rec


def signs_from_record(record, T: int) -> np.ndarray:
    """The signs (T, 2) of the travel rate v = ż_s − ż_p at the end of each control step of a rollout's record
    (the differences of its recorded travel z_s − z_p, the step's mean rate: the sign of v at the step's end but
    near a zero crossing), padded with the last one past an episode that ended early: a start for
    :func:`clairvoyant`'s sequential QPs."""
    travel = np.asarray(record.signals["suspension_travel_m"], dtype=float)
    travel = np.vstack([np.zeros((1, travel.shape[1])), travel])
    v = np.diff(travel, axis=0)
    s = np.where(v >= 0, 1.0, -1.0)
    if s.shape[0] < T:
        s = np.vstack([s, np.repeat(s[-1:], T - s.shape[0], axis=0)])
    return s[:T]


#: the deviation feedbacks tried by :func:`hindsight_replay`, (effort weight, travel weight) of
#: :func:`tracking_gain`; (0, 0) is the open loop (no feedback). A plan that rides the travel limit needs the heavy
#: travel weight (at 50 kN / 30 Hz, 2 s of seed 8,500,000: travel weight 0.1 ends on the travel limit, 100 runs
#: to the end at 0.215 m/s²); a saturated small actuator does best with little or no feedback.
REPLAY_GAINS = ((0.0, 0.0), (0.01, 0.1), (0.1, 1.0), (0.1, 100.0), (1.0, 100.0))


def hindsight_replay(result: ClairvoyantResult, model: ClairvoyantModel, env_id: str, env_kwargs: dict | None,
                     scenario: str, seed: int, name: str, spacing_m: float, damper_time_constant_s: float,
                     gains=REPLAY_GAINS):
    """Every chain of ``result`` (``by_start``) replayed on the nonlinear env, open loop (effort 0: no feedback)
    and closed loop (:func:`replay_closed_loop` with :func:`tracking_gain` at each of ``gains``); the best
    realised Wk among the episodes that ran to the end (else the longest-running best). All are one controller
    family, a plan of the track plus a feedback on the pod's deviation from it, chosen with hindsight like the plan.

    Returns (metrics, record, table): the chosen replay's and a list of
    ``{"start", "effort", "travel_weight", "qp_wk_rms_m_s2", "wk_rms_m_s2", "termination"}`` for every replay.
    """
    chains = result.by_start or {result.start: result}
    table, best = [], None
    for start, res in chains.items():
        for eff, tw in gains:
            if eff == 0.0:
                K = np.zeros((2, model.n))
            else:
                K = tracking_gain(model, effort_weight=float(eff), travel_weight=float(tw))
            m, rec = replay_closed_loop(res, model, env_id, env_kwargs, scenario, seed, name, spacing_m,
                                        damper_time_constant_s, K=K)
            table.append({"start": start, "effort": float(eff), "travel_weight": float(tw),
                          "qp_wk_rms_m_s2": res.wk_rms_m_s2,
                          "wk_rms_m_s2": m.wk_rms_m_s2, "termination": m.termination})
            key = (m.termination != "time_limit", -len(rec.reward), m.wk_rms_m_s2)
            if best is None or key < best[0]:
                best = (key, m, rec)
    return best[1], best[2], table


def hindsight_controller(env_id: str, env_kwargs: dict | None, scenario: str, seed: int,
                         start_records: dict | None = None, iterations: int = 8, eps: float = 1e-3,
                         gains=REPLAY_GAINS) -> dict:
    """The clairvoyant controller of one episode: the sequential QPs (from the passive run's signs and from each
    record of ``start_records``, ``{name: EpisodeRecord}`` of other controllers on the same episode), realised on
    the nonlinear env by :func:`hindsight_replay`.

    Returns ``{"metrics", "record", "result", "qp_wk_rms_m_s2", "open_loop_wk_rms_m_s2", "start", "effort",
    "replays"}``: the chosen replay's metrics (what a hindsight controller reaches on the pod: feasible, not a
    bound), the QP value of the chosen chain and the open-loop replay of the best QP chain.
    """
    heights, vehicle, act, dt, travel, floor = episode_track(env_id, env_kwargs, scenario, seed)
    T = heights.shape[0] - 1
    starts = [(k, signs_from_record(r, T)) for k, r in (start_records or {}).items()]
    res = clairvoyant(heights, vehicle, act, dt, mode="sequential", iterations=iterations, travel_limit_m=travel,
                      gap_floor_m=floor, eps=eps, start_signs=starts,
                      pitch_limit_rad=PITCH_MARGIN * pitch_limit(env_id, env_kwargs))
    model = clairvoyant_model(vehicle, act, dt)
    m, rec, table = hindsight_replay(res, model, env_id, env_kwargs, scenario, seed, "clairvoyant",
                                     vehicle.spacing_m, act.damper_time_constant_s, gains)
    chosen = min((t for t in table if t["wk_rms_m_s2"] == m.wk_rms_m_s2), key=lambda t: t["qp_wk_rms_m_s2"])
    ol = [t["wk_rms_m_s2"] for t in table if t["start"] == res.start and t["effort"] == 0.0]
    return {"metrics": m, "record": rec, "result": res, "qp_wk_rms_m_s2": chosen["qp_wk_rms_m_s2"],
            "best_qp_wk_rms_m_s2": res.wk_rms_m_s2, "open_loop_wk_rms_m_s2": ol[0] if ol else math.nan,
            "start": chosen["start"], "effort": chosen["effort"], "travel_weight": chosen["travel_weight"],
            "replays": table}


def clairvoyant_for_env(env_id: str, env_kwargs: dict | None, scenario: str, seed: int,
                        modes=("relaxed", "sequential"), iterations: int = 6, do_replay: bool = True) -> dict:
    """Both QPs on episode ``seed`` of the env, and (``do_replay``) their open-loop replays on the nonlinear env.

    Returns ``{mode: {"qp_wk_rms_m_s2", "result", "replay"}}`` (replay: :class:`EpisodeMetrics` or None).
    """
    heights, vehicle, act, dt, travel, floor = episode_track(env_id, env_kwargs, scenario, seed)
    out = {}
    for mode in modes:
        res = clairvoyant(heights, vehicle, act, dt, mode=mode, iterations=iterations, travel_limit_m=travel,
                          gap_floor_m=floor)
        rep = replay(res.actions, env_id, env_kwargs, scenario, seed, f"clairvoyant_{mode}") if do_replay else None
        out[mode] = {"qp_wk_rms_m_s2": res.wk_rms_m_s2, "result": res, "replay": rep}
    return out



# --- the benchmark's --bound: the clairvoyant of one evaluated episode, cached --------------------------------------

#: bump when what :func:`episode_clairvoyant` computes changes (its cache entries are then recomputed)
EPISODE_CLAIRVOYANT_VERSION = 1
#: the sequential QPs' chain length in :func:`episode_clairvoyant`
EPISODE_ITERATIONS = 8
#: the reference whose travel-rate signs start a second chain of QPs (besides the passive run's)
EPISODE_START_REFERENCE = "preview_lqr"


def applies(env_id: str, env_kwargs: dict | None) -> tuple[bool, str]:
    """(whether :func:`episode_clairvoyant` applies to episodes of this env, why not): the pod (two corners) with
    physical actuators, at a constant speed, without domain randomisation (the QP's model is the nominal pod)."""
    import gymnasium as gym

    kw = dict(env_kwargs or {})
    if kw.get("speed_profile") not in (None, "constant"):
        return False, "a speed profile (the QP's model holds the speed)"
    if kw.get("domain_randomization"):
        return False, "domain randomisation (the QP's model is the nominal pod)"
    try:
        env = gym.make(env_id, **kw)
    except Exception as e:  # noqa: BLE001 - an env the bound cannot build is one it does not apply to
        return False, f"the env could not be built ({type(e).__name__}: {e})"
    try:
        core = getattr(env.unwrapped, "core", None)
        if core is None or getattr(core, "n_corners", 0) != 2:
            return False, "not the pod (the QP is the two-corner pod's)"
        if core.actuators.mode != "physical":
            return False, (f"{core.actuators.mode!r} actuators (the QP is for physical ones: force limit, lags, "
                           "dissipative damper)")
        return True, ""
    finally:
        env.close()


def _cache_path(env_id, env_kwargs, scenario, seed):
    """The cache file of one episode's :func:`episode_clairvoyant` (a Path)."""
    import hashlib
    import json
    from pathlib import Path

    from .tuning import user_cache_path

    # what the episode resolves to, not only what was asked: the track itself and the hardware and limits the env
    # builds (a change of the env's defaults must not serve an old entry)
    heights, vehicle, act, dt, travel, floor = episode_track(env_id, env_kwargs, scenario, seed)
    resolved = {"track_sha256": hashlib.sha256(np.ascontiguousarray(heights, dtype=np.float64).tobytes()).hexdigest(),
                "vehicle": repr(vehicle), "actuators": repr(act), "dt_s": float(dt), "travel_limit_m": travel,
                "gap_floor_m": floor}
    ident = {"env_id": env_id, "env_kwargs": env_kwargs or {}, "scenario": scenario, "seed": int(seed),
             "version": EPISODE_CLAIRVOYANT_VERSION, "iterations": EPISODE_ITERATIONS,
             "start": EPISODE_START_REFERENCE, "gains": REPLAY_GAINS, "resolved": resolved}
    text = json.dumps(ident, sort_keys=True, default=repr, separators=(",", ":"))
    key = hashlib.sha256(text.encode()).hexdigest()[:20]
    return Path(user_cache_path()).parent / "clairvoyant" / f"{key}.json"


def episode_clairvoyant(env_id: str, env_kwargs: dict | None, scenario: str, seed: int, cache: bool = True) -> dict:
    """The clairvoyant controller of one benchmark episode, for :func:`hyperloop_env.plugins.register_clairvoyant`.

    :func:`hindsight_controller` with the passive run's and ``preview_lqr``'s (:data:`EPISODE_START_REFERENCE`)
    travel-rate signs as the starts, :data:`EPISODE_ITERATIONS` QPs a chain, realised on the nonlinear env with the
    deviation feedbacks of :data:`REPLAY_GAINS`. Returns ``{"applies", "reason", "wk_rms_m_s2" (the replay on the
    env: a feasible hindsight controller, not a certified bound), "qp_wk_rms_m_s2", "open_loop_wk_rms_m_s2",
    "termination", "start", "seconds"}``. Cached on disk (the user cache's ``clairvoyant/``, as
    :mod:`baselines.tuning`'s) keyed by the env id, every env argument, the scenario, the seed, what they resolve to
    (a hash of the episode's track, the vehicle, actuators, step and limits the env builds) and this procedure's
    settings; ``cache=False`` computes it anew (and does not store it).
    """
    import json
    import time
    import warnings

    from hyperloop_env.utils.io import atomic_write_text

    ok, why = applies(env_id, env_kwargs)
    if not ok:
        return {"applies": False, "reason": why}
    path = _cache_path(env_id, env_kwargs, scenario, seed)
    if cache and path.is_file():
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):  # a damaged entry: computed again
            pass
    import gymnasium as gym

    from hyperloop_env import plugins
    from hyperloop_env.metrics.evaluation import rollout

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        entry = plugins.controller_entry(EPISODE_START_REFERENCE)
        env = gym.make(env_id, **entry.env_kwargs_for(env_kwargs))
        try:
            ref = plugins.make_controller(EPISODE_START_REFERENCE, env)
        finally:
            env.close()
        rec = rollout(ref, env_id, env_kwargs, scenario, [int(seed)], name=EPISODE_START_REFERENCE)[0]
        hc = hindsight_controller(env_id, env_kwargs, scenario, seed, start_records={EPISODE_START_REFERENCE: rec},
                                  iterations=EPISODE_ITERATIONS)
    m = hc["metrics"]
    out = {"applies": True, "reason": "", "seed": int(seed), "scenario": scenario,
           "wk_rms_m_s2": float(m.wk_rms_m_s2), "termination": m.termination,
           "qp_wk_rms_m_s2": float(hc["qp_wk_rms_m_s2"]), "open_loop_wk_rms_m_s2": float(hc["open_loop_wk_rms_m_s2"]),
           "start": hc["start"], "effort_weight": hc["effort"], "travel_weight": hc["travel_weight"],
           "mean_actuator_power_W": float(m.mean_actuator_power_W), "seconds": time.perf_counter() - t0}
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(out, indent=1))
    return out


def register() -> None:
    """Register :func:`episode_clairvoyant` in :mod:`hyperloop_env.plugins` (the benchmark's ``--bound``)."""
    from hyperloop_env import plugins

    plugins.register_clairvoyant(episode_clairvoyant)
