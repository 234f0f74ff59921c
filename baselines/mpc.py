"""Constrained linear MPC with guideway preview, solved by OSQP (per corner, warm-started).

The model and the stage cost are :class:`baselines.preview_control.PreviewLQR`'s
(:func:`baselines.preview_control.preview_corner_model`): the corner of eq. 10 with the actuator's
30 Hz lag, the damper fixed at ``c v`` inside the model, the evaluator's digital Wk filter,
and the preview window as states. Over a horizon of H steps the MPC minimises

``Σ_{j<H} |C_z X_j + D_z a_j|² + X_Hᵀ P X_H``  subject to
``X_j+1 = A X_j + B a_j``, ``|a_j| ≤ 1`` (the actuator's ±F_max), ``|Δ_j| ≤ Δ_b`` (j = 1…H),

with P the Riccati solution of the same problem (so that, when no constraint is active,
the first move is exactly the LQR's: Bellman's principle; ``tests/baselines/test_preview_control.py``).
The preview is the known disturbance: it is part of X_0, and the model shifts it along
the horizon (beyond the window the track is held, its expected value).

Condensed QP in the H actions U: ``X_j = Φ_j X_0 + Γ_j U``, so ``½ Uᵀ H U + (F X_0)ᵀ U``
and ``l_0 + L X_0 ≤ A_c U ≤ u_0 + L X_0``. ``H``, ``A_c``, ``F``, ``L`` depend on the model
only: OSQP is set up once (``osqp.OSQP().setup``) and each step only updates ``q``, ``l``,
``u`` and warm-starts from the previous solution of that pod and corner, shifted by one.

The damper's dissipative band. The damper is not a decision variable: in the model it
is the fixed ``c v`` with c in [c_min, c_max] (inside the band by construction), and its
command realises that (:class:`baselines.preview_control.PreviewStateFeedback`, ``"predictive"``):
overshooting to the soft side, which the env's projection clips to c_min v, and timed by
the travel rate that the LQR's closed loop predicts ℓ steps ahead (the same damper law as
``PreviewLQR``'s; timing it by this MPC's own plan instead was worse: 0.365 against 0.351
m/s² Wk on 32 training seeds). Commanding the damper inside the optimisation needs its
band ``c_min v ≤ F ≤ c_max v`` as a constraint, which is bilinear in (c, v) and, behind
the damper's 10 Hz lag, acts on the force only through a filtered command; with v held
at its current value over the horizon (an earlier attempt) it lost to the clipped
preview LQR. What the MPC adds is the actuator's bound and the travel limit as
constraints over the horizon.

If OSQP does not report success (e.g. a travel bound that no action can meet), the move is
the clipped LQR's (counted in :attr:`MPC.fallbacks`).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from hyperloop_env import plugins

from .preview_control import (
    DEFAULT_DAMPER_OVERSHOOT,
    DEFAULT_PREVIEW_S,
    DEFAULT_SOFT_DAMPING_N_S_PER_M,
    PreviewModel,
    PreviewStateFeedback,
)

__all__ = ["CondensedQP", "condensed_qp", "MPC", "DEFAULT_HORIZON_STEPS", "MPC_DEFAULT_WEIGHTS", "register"]

#: prediction horizon [control steps] (0.2 s)
DEFAULT_HORIZON_STEPS = 40
#: the MPC's weights that differ from PreviewLQR's (PreviewWeights): a lower actuator weight, since the
#: bound is a constraint here (the LQR's weight also keeps it off its bound: at 0.05 the LQR is worse)
MPC_DEFAULT_WEIGHTS = {"effort_weight": 0.05}


class CondensedQP:
    """The MPC's QP in the actions U (H,) for an initial state X_0 (n,).

    ``½ Uᵀ hessian U + (linear X_0)ᵀ U + const`` is the MPC's cost (stages and terminal);
    constraints ``lower(X_0) ≤ A_c U ≤ upper(X_0)``: the H box rows, then the travel at
    steps 1…H. ``Phi[j]``, ``Gamma[j]`` give X_j = Φ_j X_0 + Γ_j U.
    """

    def __init__(self, model: PreviewModel, P: np.ndarray, horizon: int, travel_bound_m: float):
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon!r}")
        A, B = model.A, model.B
        n, H = model.n, int(horizon)
        self.model, self.horizon, self.travel_bound_m = model, H, float(travel_bound_m)
        Phi = [np.eye(n)]
        Gam = [np.zeros((n, H))]
        for j in range(H):
            Phi.append(A @ Phi[-1])
            G = A @ Gam[-1]
            G[:, j] += B[:, 0]
            Gam.append(G)
        self.Phi, self.Gamma = Phi, Gam
        Hs = np.zeros((H, H))
        F = np.zeros((H, n))
        for j in range(H):
            Nj = model.C_z @ Gam[j]
            Nj[:, j] += model.D_z[:, 0]
            Mj = model.C_z @ Phi[j]
            Hs += Nj.T @ Nj
            F += Nj.T @ Mj
        Hs += Gam[H].T @ P @ Gam[H]
        F += Gam[H].T @ P @ Phi[H]
        self.hessian = Hs + Hs.T  # 2 Hs, symmetrised
        self.linear = 2.0 * F
        tr = model.travel_row
        T_U = np.vstack([tr @ Gam[j] for j in range(1, H + 1)])
        T_X = np.vstack([tr @ Phi[j] for j in range(1, H + 1)])
        self.A_c = np.vstack([np.eye(H), T_U])
        self.L = np.vstack([np.zeros((H, n)), -T_X])
        self.l0 = np.concatenate([-np.ones(H), np.full(H, -self.travel_bound_m)])
        self.u0 = np.concatenate([np.ones(H), np.full(H, self.travel_bound_m)])

    def q(self, X0):
        return self.linear @ X0

    def bounds(self, X0):
        s = self.L @ X0
        return self.l0 + s, self.u0 + s

    def cost(self, U, X0) -> float:
        """The stage costs of actions U from X0, summed along the prediction (the terminal cost left out)."""
        m = self.model
        X = np.asarray(X0, float)
        J = 0.0
        for j in range(self.horizon):
            J += float(m.stage_cost(X, U[j]))
            X = m.A @ X + m.B[:, 0] * U[j]
        return J


def condensed_qp(model: PreviewModel, P: np.ndarray, horizon: int, travel_bound_m: float) -> CondensedQP:
    """:class:`CondensedQP` of ``model`` with terminal cost ``P`` over ``horizon`` steps."""
    return CondensedQP(model, P, horizon, travel_bound_m)


class MPC(PreviewStateFeedback):
    """Constrained preview MPC per corner on OSQP (module docstring).

    Needs ``observe="state"`` and the env's ``preview_s``. Options: those of
    :class:`baselines.preview_control.PreviewLQR` (same model and cost; ``effort_weight`` defaults to
    0.05 here, :data:`MPC_DEFAULT_WEIGHTS`), plus ``horizon_steps``
    (H, default 40 = 0.2 s), ``travel_bound_m`` (Δ_b, default 0.9 × the env's travel limit),
    and the OSQP tolerances ``eps_abs``, ``eps_rel`` (1e-6) and ``max_iter``.

    ``solve_times_s`` collects, per pod and control step, the wall-clock time of its QPs
    (both corners: bounds, update, warm start, solve), ``solve_cpu_times_s`` the CPU time of
    the calling thread over the same span (what the QPs cost one core, without the time
    other processes took it away); ``fallbacks`` counts the QPs that fell back to the LQR
    move; :meth:`solve` runs one QP.
    """

    name = "mpc"
    OPTION_NAMES = PreviewStateFeedback.OPTION_NAMES + ("horizon_steps", "travel_bound_m", "eps_abs", "eps_rel",
                                                        "max_iter")

    def __init__(self, env, preview_s: float | None = None, horizon_steps: int = DEFAULT_HORIZON_STEPS,
                 travel_bound_m: float | None = None,
                 damping_N_s_per_m: float = DEFAULT_SOFT_DAMPING_N_S_PER_M, damper: str = "predictive",
                 damper_lead_steps: float | None = None,
                 damper_overshoot: float = DEFAULT_DAMPER_OVERSHOOT, eps_abs: float = 1e-6, eps_rel: float = 1e-6,
                 max_iter: int = 4000, **weights):
        import osqp

        self._osqp = osqp
        self.qp = None
        super().__init__(env, preview_s, damping_N_s_per_m, damper, damper_lead_steps, damper_overshoot,
                         **{**MPC_DEFAULT_WEIGHTS, **weights})
        H = int(horizon_steps)
        if H != horizon_steps or H < 1:
            raise ValueError(f"mpc: horizon_steps must be an integer >= 1, got {horizon_steps!r}")
        bound = 0.9 * self.spec.task.travel_limit_m if travel_bound_m is None else float(travel_bound_m)
        if not (bound > 0 and math.isfinite(bound)):
            raise ValueError(f"mpc: travel_bound_m must be > 0, got {travel_bound_m!r}")
        for name, v in (("eps_abs", eps_abs), ("eps_rel", eps_rel)):
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"mpc: {name} must be > 0, got {v!r}")
        if int(max_iter) != max_iter or max_iter < 1:
            raise ValueError(f"mpc: max_iter must be an integer >= 1, got {max_iter!r}")
        self.qp = condensed_qp(self.model, self.design.P, H, bound)
        self.settings = dict(eps_abs=float(eps_abs), eps_rel=float(eps_rel), max_iter=int(max_iter))
        qp = self.qp
        self._P_csc = sp.triu(sp.csc_matrix(qp.hessian), format="csc")
        self._A_csc = sp.csc_matrix(qp.A_c)
        self._solved = osqp.SolverStatus.OSQP_SOLVED
        self.options.update(horizon_steps=H, travel_bound_m=bound, **self.settings)
        self.solve_times_s: list[float] = []
        self.solve_cpu_times_s: list[float] = []
        self.fallbacks = 0
        self.n_solves = 0
        self._allocate(0)

    def new_solver(self):
        """An OSQP solver set up with this MPC's QP (``q = 0``, the bounds of X_0 = 0)."""
        qp = self.qp
        s = self._osqp.OSQP()
        # polishing off: OSQP 1.x prints a line on every solve without an active set (osqp/osqp#785),
        # and the ADMM solution at eps 1e-6 is as close as the tests need
        s.setup(P=self._P_csc, q=np.zeros(qp.horizon), A=self._A_csc, l=qp.l0.copy(), u=qp.u0.copy(),
                verbose=False, warm_starting=True, polishing=False, **self.settings)
        return s

    def _allocate(self, n):
        super()._allocate(n)
        if self.qp is None:
            return
        nc = self.spec.n_corners
        self._solvers = [[self.new_solver() for _ in range(nc)] for _ in range(n)]
        self._xw = np.zeros((n, nc, self.qp.horizon))
        self._yw = np.zeros((n, nc, self.qp.A_c.shape[0]))

    def _compute(self, obs, starts):
        # a new episode starts from a fresh solver and a zero plan, so that a pod's actions do not depend on
        # the episodes before it (nor on the other pods of a batch: each pod and corner has its own QP)
        for i in np.flatnonzero(starts):
            self._solvers[i] = [self.new_solver() for _ in range(self.spec.n_corners)]
            self._xw[i] = 0.0
            self._yw[i] = 0.0
        return super()._compute(obs, starts)

    def solve(self, X0: np.ndarray, solver=None, x_warm=None, y_warm=None):
        """One QP from X0 (n,): ``(U, y, ok)``, the actions over the horizon, the duals, success.

        ``solver``: an OSQP object from :meth:`new_solver` (default: a fresh one).
        """
        qp = self.qp
        s = self.new_solver() if solver is None else solver
        lo, up = qp.bounds(X0)
        s.update(q=qp.q(X0), l=lo, u=up)
        if x_warm is not None:
            s.warm_start(x=x_warm, y=y_warm)
        r = s.solve(raise_error=False)
        self.n_solves += 1
        return r.x, r.y, r.info.status_val == self._solved

    def _actuator_action(self, X):
        N, nc = X.shape[:2]
        a = np.empty((N, nc))
        H = self.qp.horizon
        for i in range(N):
            t0, c0 = time.perf_counter(), time.thread_time()
            for c in range(nc):
                X0 = X[i, c]
                xw = np.append(self._xw[i, c, 1:], self._xw[i, c, -1])  # the last plan, shifted by one
                U, y, ok = self.solve(X0, self._solvers[i][c], xw, self._yw[i, c])
                if ok:
                    self._xw[i, c] = U
                    self._yw[i, c] = y
                else:  # the clipped LQR move, and its plan as the next warm start
                    self.fallbacks += 1
                    U = np.full(H, np.clip(-(X0 @ self._K), -1.0, 1.0))
                    self._xw[i, c] = U
                    self._yw[i, c] = 0.0
                a[i, c] = U[0]
            self.solve_times_s.append(time.perf_counter() - t0)
            self.solve_cpu_times_s.append(time.thread_time() - c0)
        return a


def register() -> None:
    """Register ``mpc`` in :mod:`hyperloop_env.plugins` (``observe="state"``, 0.5 s of preview)."""
    def make_mpc(env, **options):
        return MPC(env, **options)

    plugins.register_controller(
        "mpc", make_mpc, observe="state", env_overrides={"preview_s": DEFAULT_PREVIEW_S},
        description="constrained MPC (OSQP) with 0.5 s of guideway preview: actuator bound, travel limit, "
                    "Wk-weighted cost, LQR terminal cost (full state)")
