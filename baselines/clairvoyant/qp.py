"""The clairvoyant QP: the discrete augmented pod and the whole episode as one sparse OSQP QP on it.

:func:`clairvoyant_model` discretises the linearised pod (its actuator and damper lags, each corner's Wk
filter as augmented states) exactly for the env's zero-order hold on the commands; :func:`clairvoyant`
builds the whole-episode QP once (the command box, the travel, pitch and gap rows, the damper's
dissipative band for a sign pattern of v) and solves it in either convexification: ``"relaxed"``
(the convex hull, the lower bound the hardware study reports as ``clairvoyant_bound``) or
``"sequential"`` (iterated sign-fixed QPs from the passive run's signs and from
:func:`signs_from_record` of reference rollouts: feasible, not a bound). The model, both
convexifications and what they measure: :mod:`baselines.clairvoyant`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from hyperloop_env.model.linear import pod_state_space
from hyperloop_env.model.params import ActuatorParams, VehicleParams

from ..preview_model import digital_weighting_ss

__all__ = ["ClairvoyantModel", "ClairvoyantResult", "clairvoyant_model", "clairvoyant", "signs_from_record"]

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
