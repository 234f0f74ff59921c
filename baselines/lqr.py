"""The discrete full-state LQR of each corner (``lqr``) and its design from an :class:`EnvSpec`.

:func:`lqr_design_for` is shared with :class:`baselines.lqg.LQGController`. Re-exported by
:mod:`baselines.controllers` (see there for the registry and ``make_controller``).
"""

from __future__ import annotations

import dataclasses

import control
import numpy as np

from . import design
from .base import DiscreteRealisation, EnvSpec, LinearController, measurement_matrix

__all__ = ["LQRController", "lqr_options", "lqr_design_for", "DEFAULT_LQR_TRAVEL_WEIGHT"]

#: LQR travel weight w_x (the env's reward uses 0.1; see LQRController)
DEFAULT_LQR_TRAVEL_WEIGHT = 10.0


def lqr_options(spec: EnvSpec, cost="integral", damper="lqr", damper_coefficient_N_s_per_m=None, damper_lag=False,
                **weights) -> dict:
    """All the options of :class:`LQRController` for ``spec``, the defaults filled in (checked, not designed)."""
    t = spec.task
    q = spec.corner
    defaults = dict(acc_ref_m_s2=t.acc_ref_m_s2, travel_weight=DEFAULT_LQR_TRAVEL_WEIGHT,
                    travel_limit_m=t.travel_limit_m,
                    gap_weight=t.gap_weight, gap_scale_m=q.equilibrium_gap_m - t.min_gap_m,
                    effort_weight=t.effort_weight, damper_weight=t.effort_weight)
    unknown = sorted(set(weights) - set(defaults))
    if unknown:
        raise ValueError(f"lqr: unknown option(s) {unknown}; accepted: {sorted(defaults)}")
    if cost not in design.LQR_COSTS:
        raise ValueError(f"lqr: cost must be one of {', '.join(map(repr, design.LQR_COSTS))}, got {cost!r}")
    if not isinstance(damper_lag, (bool, np.bool_)):
        raise ValueError(f"lqr: damper_lag must be True or False, got {damper_lag!r}")
    if damper not in design.LQR_DAMPER_MODES:
        raise ValueError(f"lqr: damper must be one of {', '.join(design.LQR_DAMPER_MODES)}, got {damper!r}")
    if cost == "reward":  # the env's own cost, weights included: the optimum of the LQ problem
        defaults.update(travel_weight=t.travel_weight, damper_weight=t.damper_weight)
    defaults.update(weights)
    if cost != "reward" and (defaults["effort_weight"] <= 0 or defaults["damper_weight"] <= 0):
        # the env allows effort_weight = 0; R needs a positive weight
        defaults["effort_weight"] = defaults["effort_weight"] or 1e-4
        defaults["damper_weight"] = defaults["damper_weight"] or 1e-4
    if damper == "fixed" and damper_coefficient_N_s_per_m is None:
        damper_coefficient_N_s_per_m = q.secondary_damping_N_s_per_m
    return dict(defaults, cost=cost, damper=damper, damper_coefficient_N_s_per_m=damper_coefficient_N_s_per_m,
                damper_lag=bool(damper_lag))


def lqr_design_for(spec: EnvSpec, **options) -> tuple[design.LQRDesign, dict]:
    """The per-corner LQR of :class:`LQRController` for ``spec`` with these options: ``(design, options)``.

    ``options`` are all of them, the defaults filled in (:func:`lqr_options`);
    :class:`baselines.lqg.LQGController` designs its gain through the same function.
    """
    opts = lqr_options(spec, **options)
    weights = {k: opts[k] for k in (f.name for f in dataclasses.fields(design.LQRWeights))}
    try:
        d = design.lqr_design(spec.corner, spec.actuators, spec.control_dt_s, design.LQRWeights(**weights),
                              opts["cost"], rk4_substeps=spec.substeps if opts["cost"] in ("reward", "wk") else None,
                              damper=opts["damper"], damper_coefficient_N_s_per_m=opts["damper_coefficient_N_s_per_m"],
                              damper_lag=opts["damper_lag"])
    except ValueError as e:
        raise ValueError(f"lqr: {e}") from None
    return d, opts


class LQRController(LinearController):
    """Discrete full-state LQR per corner (``control.dlqr`` on the ZOH model at the env's step).

    Needs ``observe="state"``. Per corner the state is
    ``x = [z_p − z_t, ż_p, z_s − z_t, ż_s]`` (+ the actuator force F_a in physical
    mode, where the actuator's 30 Hz lag is part of the model); positions are relative
    to the track under the corner (observed), see :func:`baselines.design.lqr_design`.
    The action is ``−K x`` (both channels, in [-1, 1] units), clipped.

    Weights (:class:`baselines.design.LQRWeights`), by default the env's reward
    weights read from the env, except the travel weight: stage cost ``(a_s/a_ref)² + w_x (Δ/Δ_max)² +
    w_h ((h−h0)/(h0 − h_min))² + w_u a_act² + w_d a_damp²`` with the body acceleration
    as an output ``a_s = C x + D u``. ``cost="sampled"``: the outputs at the samples,
    ``Q = CᵀC``, ``N = CᵀD``, ``R = DᵀD + diag(w_u, w_d)``. ``cost="integral"``
    (default): the same weights on the mean over each step of the continuous outputs
    (Van Loan's exact discretisation of the continuous cost), which also sees the body
    acceleration between the samples and gives about half the Wk-weighted body
    acceleration of the sampled form on ``roughness`` (ideal actuators, 200 Hz).
    Defaults a_ref = 1 m/s², Δ_max = 0.04 m, w_h = 0.1, h0 − h_min = 0.031 m,
    w_u = 0.01 (the env's), w_d = w_u (the env does not penalise the damper; some
    weight keeps R > 0, since both forces act at the same place), and w_x = 10
    instead of the reward's 0.1: with 0.1 the LQR softens the secondary so much that
    the travel on ``roughness`` comes within 1 mm of the 40 mm termination limit
    (ideal actuators, 32 seeds; a quadratic cost does not see the hard limit); w_x = 10
    halves the peak travel (22 mm) at the same Wk-weighted body acceleration
    (0.89 m/s² ideal; 1.04 instead of 1.13 physical). Options: ``acc_ref_m_s2``, ``travel_weight``, ``travel_limit_m``,
    ``gap_weight``, ``gap_scale_m``, ``effort_weight``, ``damper_weight``, ``cost``.
    ``cost="reward"`` designs on exactly the env's per-step cost with the env's own
    weights (travel 0.1, free damper): the optimum of the linear quarter env with ideal
    actuators, the reference of the LQ benchmark (``docs/benchmarks.md``).
    ``cost="wk"``: the evaluator's own comfort metric, the step-mean body acceleration
    through the evaluator's discrete Wk filter (whose states the controller runs).

    The damper (options ``damper``, ``damper_coefficient_N_s_per_m``, ``damper_lag``):
    by default (``damper="lqr"``) the LQR commands it like the actuator, as if its
    command acted at once. A semi-active damper can only dissipate, and the env's
    physical damper projects the command onto ``{c (ż_s − ż_p) : c_min ≤ c ≤ c_max}``,
    which discards most of what an LQR asks of it; ``damper="fixed"`` holds it at the
    coefficient ``damper_coefficient_N_s_per_m`` (default b_s; physical mode: within
    [c_min, c_max], which the damper realises) and designs the actuator alone on that
    corner. ``damper_lag=True`` makes the damper's 10 Hz lag (physical mode) a state of
    the design model; the controller computes that state exactly from its own clipped
    commands, as the env's lag does. These defaults are the original design: the
    benchmark's ``lqr`` is the tuned one (:mod:`baselines.tuning`; ``lqr_default`` in
    :mod:`hyperloop_env.plugins` is this one).

    For the pod the same gain runs on each corner's state: at the default spacing
    L = 2√(I_θ/m) the body's mass matrix in the corner coordinates is diagonal and
    each corner is exactly the quarter suspension with m_s = m/2 (the remaining
    coupling is the drag moment's small gap dependence, eq. 15's K_xz). With another
    L the corners couple through the body and this per-corner gain is only an
    approximation.

    ``riccati_cost(x0)`` returns ``x0ᵀ P x0``, the optimal infinite-horizon cost
    ``Σ_k x_kᵀQx_k + 2x_kᵀNu_k + u_kᵀRu_k`` from ``x0`` (summed over corners for an
    (n_corners, n) array); ``P``, ``K``, ``Q``, ``R``, ``N`` and ``design`` are exposed.
    """

    name = "lqr"
    OPTION_NAMES = ("acc_ref_m_s2", "travel_weight", "travel_limit_m", "gap_weight", "gap_scale_m", "effort_weight",
                    "damper_weight", "cost", "damper", "damper_coefficient_N_s_per_m", "damper_lag")

    def __init__(self, spec: EnvSpec, **options):
        if spec.observe != "state":
            raise ValueError("lqr: full-state feedback needs an env made with observe='state' "
                             f"(this env has observe={spec.observe!r})")
        self.design, self.options = lqr_design_for(spec, **options)
        d = self.design
        block = design.STATE_BLOCK
        rows = [[(1.0, "z_p"), (-1.0, "z_t")], [(1.0, "zdot_p")], [(1.0, "z_s"), (-1.0, "z_t")], [(1.0, "zdot_s")]]
        if d.n_measured == 5:
            rows.append([(1.0, "actuator_force")])
        names = d.states[:d.n_measured]
        self._internal = _InternalStates(d)
        super().__init__(spec, measurement_matrix(block, rows), self._internal.linear_filter(spec.control_dt_s), names)

    def _compute(self, obs, starts):
        if self._internal.n == 0:  # a static gain: the LinearController's D
            return super()._compute(obs, starts)
        m = obs[:, self._idx] @ self.measurement_matrix.T  # (N, n_c, n_measured)
        if starts.any():
            self._x[starts] = self._internal.initial(m[starts])
        u, self._x = self._internal.step(self._x, m)
        return u.reshape(obs.shape[0], self.n_act)

    def discrete_realisation(self) -> DiscreteRealisation:
        """As :meth:`LinearController.discrete_realisation`; with internal states (the damper's lag, the Wk
        filter) ``C = −K Ξ_c``, ``D = −K Ξ_m``, the clipped action fed back (``F = Ψ``) and ``ż_s,prev``
        starting at the first ż_s (``initial``)."""
        if self._internal.n == 0:
            return super().discrete_realisation()
        it = self._internal
        X0 = it.initial(np.eye(self.measurement_matrix.shape[0])).T  # the state is linear in m at the start
        return DiscreteRealisation(it.Pc.copy(), it.Pm.copy(), -(it.K @ it.Xc), -(it.K @ it.Xm), it.Psi.copy(),
                                   X0, self.measurement_matrix.copy(), self._idx.copy(), self.control_dt_s,
                                   self.measurement_names)

    def closed_loop(self, observe: str | None = None) -> control.StateSpace:
        """As :meth:`LinearController.closed_loop`; a design with the damper's lag (``damper_lag``) is closed
        on the sampled corner with that lag (:func:`baselines.design.sampled_plant`), as the env has it."""
        if self.design.lag_index is None:
            return super().closed_loop(observe)
        plant = design.sampled_plant(self.spec.corner, self.spec.actuators, self.control_dt_s,
                                     observe or self.observe, damper_lag=True)
        return design.close_loop(plant, self.output_map())

    @property
    def P(self) -> np.ndarray:
        return self.design.P

    @property
    def K(self) -> np.ndarray:
        return self.design.K

    @property
    def Q(self) -> np.ndarray:
        return self.design.Q

    @property
    def R(self) -> np.ndarray:
        return self.design.R

    @property
    def N(self) -> np.ndarray:
        return self.design.N

    def riccati_cost(self, x0) -> float:
        """``x0ᵀ P x0``; ``x0`` (n,) in the design coordinates, or (n_corners, n) summed over corners."""
        x0 = np.atleast_2d(np.asarray(x0, dtype=float))
        if x0.shape[-1] != self.P.shape[0]:
            raise ValueError(f"lqr: x0 must have {self.P.shape[0]} entries {self.design.states}, got {x0.shape}")
        return float(np.einsum("ci,ij,cj->", x0, self.P, x0))

    def design_state(self, observation) -> np.ndarray:
        """The measured LQR states of each corner from observations: (n_corners, n) or (N, n_corners, n)."""
        obs, single = self._check_observation(observation)
        x = obs[:, self._idx] @ self.measurement_matrix.T
        return x[0] if single else x


class _InternalStates:
    """The LQR states that the state observation does not carry, computed exactly by the controller.

    Per corner, the controller's state is ``c = [û_d (the damper's lag state, if
    modelled), w (the Wk filter's state after the previous step), ż_s,prev]``. With
    the measured states m: ``a = (ż_s − ż_s,prev)/dt``, ``w ← A_w w + B_w a``,
    ``ξ = [m, û_d, w]``, ``action = −K ξ``, and ``û_d ← α û_d + (1 − α) F_d clip(a_damp)``
    (the env's lag, exact for a held command). The design's ξ is the first ``len(ξ)``
    entries: ``ξ = Ξ_c c + Ξ_m m``; ``c+ = Φ_c c + Φ_m m + Ψ clip(action)``.
    """

    def __init__(self, d: design.LQRDesign):
        nm = d.n_measured
        nxi = len(d.states)
        lag = d.lag_index
        nw = d.n_wk
        ws = nxi - nw
        self.K = d.K
        self.n = (1 if lag is not None else 0) + (nw + 1 if nw else 0)
        n = self.n
        self.Xc = np.zeros((nxi, n))
        self.Xm = np.zeros((nxi, nm))
        self.Xm[:nm, :nm] = np.eye(nm)
        self.Pc = np.zeros((n, n))
        self.Pm = np.zeros((n, nm))
        self.Psi = np.zeros((n, 2))
        self.p_index = None
        j = 0
        if lag is not None:
            self.Xc[lag, j] = 1.0
            self.Pc[j, j] = d.lag_decay
            self.Psi[j, 1] = (1.0 - d.lag_decay) * d.input_scale_N[1]
            j += 1
        if nw:
            Aw, Bw, _, _ = d.wk_filter
            cw = slice(j, j + nw)
            self.p_index = j + nw
            self.Xc[ws:, cw] = Aw
            self.Xm[ws:, 3] = Bw / d.dt_s
            self.Xc[ws:, self.p_index] = -Bw / d.dt_s
            self.Pc[cw] = self.Xc[ws:]
            self.Pm[cw] = self.Xm[ws:]
            self.Pm[self.p_index, 3] = 1.0
        self.scale = d.input_scale_N

    def initial(self, m):
        """The state at an episode's start (the env starts at rest): zeros, ż_s,prev = ż_s."""
        c = np.zeros(m.shape[:-1] + (self.n,))
        if self.p_index is not None:
            c[..., self.p_index] = m[..., 3]
        return c

    def step(self, c, m):
        """Actions (…, 2) [-1, 1 units, unclipped] and the next state from the state c and measurements m."""
        xi = c @ self.Xc.T + m @ self.Xm.T
        u = -(xi @ self.K.T)
        return u, c @ self.Pc.T + m @ self.Pm.T + np.clip(u, -1.0, 1.0) @ self.Psi.T

    def linear_filter(self, dt_s) -> control.StateSpace:
        """The controller as an LTI filter from m to ``[F_cmd, u_d]`` [N] (no clipping), for the linear analysis."""
        KXc, KXm = self.K @ self.Xc, self.K @ self.Xm
        S = np.diag(self.scale)
        return control.ss(self.Pc - self.Psi @ KXc, self.Pm - self.Psi @ KXm, -S @ KXc, -S @ KXm, dt_s)
