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
    on the lagged realised command, and the QPs iterated (the passive run's signs first; a
    step the previous QP pinned to v = 0 has its sign flipped, so a zero crossing can move; each
    QP's start is feasible for the next, so the objective never rises). Each iterate is a
    damper trajectory the real, lagged, dissipative damper can follow (at the control
    instants) — **feasible, not a bound**: it is an upper estimate of the clairvoyant optimum,
    the best Wk found with hindsight: ``clairvoyant``. Its (F_cmd, u_c) sequence is replayed
    open loop on the nonlinear env (:func:`replay`), which measures the linearisation gap.

The true clairvoyant optimum on the linear model lies between the two. Both are a whole-episode
QP (no windows): at the default 5 s / 5 ms about 28 000 variables (the Wk outputs eliminated into
the cost).

As measured, the relaxed bound is nearly vacuous: with the hull's lag-free ±D "damper" beside the
actuator the whole track can be cancelled, and its optimum falls towards 0 as OSQP's tolerance
tightens (2 s of seed 8,500,000 at 50 kN / 200 Hz: 0.071, 0.030, 0.0031 m/s² at eps 1e-3, 1e-4,
1e-5). It is a valid lower bound, and a useless one: what knowing the track is worth with real
hardware is measured by the sequential iterate, not by it. A tighter convex relaxation of the
damper's sector (an S-lemma/SDP one) is not attempted here.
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
           "replay", "clairvoyant_for_env"]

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
    (QPs solved) and ``history`` (the Wk after each); ``status`` OSQP's last status."""

    mode: str
    actions: np.ndarray
    states: np.ndarray
    wk_outputs: np.ndarray
    wk_rms_m_s2: float
    iterations: int
    history: list
    status: str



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
                 banded: bool):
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
            rows = [sp.hstack([dyn_x, dyn_u])]
            lo, up = [rhs_dyn], [rhs_dyn]
        else:
            rows = [sp.hstack([dyn_x, dyn_u, sp.csr_matrix((nx, ny))]), sp.hstack([out_x, out_u, sp.eye(ny)])]
            lo, up = [rhs_dyn, rhs_out], [rhs_dyn, rhs_out]
            P = sp.block_diag([sp.csc_matrix((nx + nu, nx + nu)), 2.0 * sp.eye(ny)], format="csc")
            q = np.zeros(nx + nu + ny)
        rows.append(sp.hstack([sp.csr_matrix((nu, nx)), sp.eye(nu), sp.csr_matrix((nu, ny))]))  # |a| <= 1
        lo.append(-np.ones(nu))
        up.append(np.ones(nu))
        if travel_limit_m is not None and math.isfinite(travel_limit_m):  # at X_1..X_T, rows in mm
            R = sp.kron(Id, sp.csr_matrix(1e3 * model.travel_rows * scale[None, :]))
            rows.append(sp.hstack([R, sp.csr_matrix((2 * T, nu + ny))]))
            lo.append(np.full(2 * T, -1e3 * travel_limit_m))
            up.append(np.full(2 * T, 1e3 * travel_limit_m))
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
        if r.x is None or not np.all(np.isfinite(r.x)):
            return None, status
        self.solver.warm_start(x=r.x, y=r.y)
        return np.clip(r.x[self.nx:self.nx + self.nu].reshape(self.T, self.m), -1.0, 1.0), status


def _v_of(model: ClairvoyantModel, X: np.ndarray) -> np.ndarray:
    return X[1:] @ model.v_rows.T  # (T, 2): ż_s − ż_p at X_1..X_T


def clairvoyant(heights_m: np.ndarray, vehicle: VehicleParams | None = None, actuators: ActuatorParams | None = None,
                dt_s: float = 0.005, mode: str = "sequential", iterations: int = 6, travel_limit_m: float = 0.04,
                gap_floor_m: float | None = None, eps: float = 1e-4, max_iter: int = 40000,
                rtol: float = 1e-3) -> ClairvoyantResult:
    """The clairvoyant QP (module docstring) on the corners' guideway heights.

    Parameters
    ----------
    heights_m : (T+1, 2) guideway height under the front and rear corner at the control instants 0…T.
    mode : "relaxed" (the lower bound) or "sequential" (a feasible dissipative damper; iterated QPs).
    iterations : the most QPs of "sequential" (it stops earlier once the Wk improves by less than rtol).
    travel_limit_m : |z_s − z_p| bound (the env's episode-end limit); None for none.
    gap_floor_m : gap deviation z_p − z_t floor (min_gap_m − h0, negative), or None.
    """
    if mode not in ("relaxed", "sequential"):
        raise ValueError(f"clairvoyant: mode must be 'relaxed' or 'sequential', got {mode!r}")
    heights_m = np.asarray(heights_m, dtype=float)
    if heights_m.ndim != 2 or heights_m.shape[1] != 2 or heights_m.shape[0] < 2:
        raise ValueError(f"clairvoyant: heights_m must be (T+1, 2) with T >= 1, got {heights_m.shape}")
    model = clairvoyant_model(vehicle, actuators, dt_s, damper_lag=(mode == "sequential"))
    d = _track_inputs(heights_m)
    T = d.shape[0]

    def wk_of(Y):
        return float(np.sqrt(np.mean(Y**2)))

    qp = _EpisodeQP(model, d, travel_limit_m, gap_floor_m, eps, max_iter, banded=(mode == "sequential"))
    if mode == "relaxed":
        a, status = qp.solve()
        if a is None:
            raise RuntimeError(f"clairvoyant: the relaxed QP failed ({status})")
        X, Y = model.simulate(a, d)
        return ClairvoyantResult("relaxed", a, X, Y, wk_of(Y), 1, [wk_of(Y)], status)
    best_a = np.zeros((T, 4))  # the passive run: feasible for its own signs
    X, Y = model.simulate(best_a, d)
    best = wk_of(Y)
    history = [best]
    v = _v_of(model, X)
    signs = np.where(v >= 0, 1.0, -1.0)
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

