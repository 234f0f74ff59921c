"""Guideway preview control: a Wk-weighted LQR on the corner model augmented by the track ahead.

The env's ``preview_s`` appends, per corner, the surveyed track heights at the positions
the corner reaches after 1, …, N control steps. This module turns the linear corner of
eq. 10 into a discrete model whose state carries that preview window, designs the
infinite-horizon LQR on it once (:func:`preview_lqr_design`), and runs it behind SB3's
``predict`` (:class:`PreviewLQR`). :mod:`baselines.mpc` solves the constrained problem on
the same model and cost.

The design model (:func:`preview_corner_model`), per corner, at the control step h
-----------------------------------------------------------------------------------
State ``X = [x, w, d]``:

* ``x = [z_p − z_t, ż_p, z_s − z_t, ż_s, F_a]``: the corner of eq. 10 with positions
  relative to the track under the corner now (a constant track offset is an equilibrium,
  see :func:`baselines.design.lqr_design`) and the primary actuator's force ``F_a`` (its
  first-order lag, physical mode). The damper is the fixed ``c v`` (v = ż_s − ż_p, c =
  ``damping_N_s_per_m``), or, with ``damper_lag=True``, ``b_s v + u_d`` with ``u_d`` its
  realised command (the state of its lag, appended to x) following the law ``(c − b_s) v``.
* ``w``: the states of the ISO 2631-1 Wk filter of the evaluator
  (:func:`hyperloop_env.metrics.criteria.weighting_sos` at 1/h, the digital filter that
  :func:`hyperloop_env.metrics.evaluation.episode_metrics` applies), driven by the body
  acceleration the env reports, the mean over the step ``a_k = (ż_s,k+1 − ż_s,k)/h``.
* ``d = [d_1 … d_N]``, ``d_i = z_t(k+i) − z_t(k)``: the preview, relative to the track now.
  One step later the window has moved by one: ``d_i ← d_(i+1) − d_1``, and the farthest
  one is the unseen track, ``d_N ← d_N − d_1 + ω_k`` with ``ω_k = z_t(k+N+1) − z_t(k+N)``
  the track's increment, unknown and zero mean: a random walk, which is what eq. 17's
  roughness (PSD ∝ 1/Ω²) is. With N = 0 the increment over the step is ω itself.

Between the samples the track is taken linear from z_t(k) to z_t(k+1) (first-order
hold; the step covers 0.75 m at 150 m/s), and the model is the exact exponential of the
continuous one over the step with the actuator command held (the env's zero-order hold).

Input: the actuator action ``a`` in [-1, 1] units (``F_cmd = a F_max``).

The damper (:class:`PreviewStateFeedback`). The semi-active damper can only realise
``c v`` with ``c_min ≤ c ≤ c_max``, and its command reaches it through a 10 Hz lag
(τ_d = 15.9 ms, 3.2 control steps). Asking an LQR to command it freely fails (the
projection onto the band discards most of what it asks). Here it is no decision
variable: the design model holds it at a fixed soft ``c v``, which is inside the band, and
the command makes the env's damper realise about that: ``u_d,cmd = κ (c − b_s) v̂`` with
v̂ the travel rate the LQR's closed loop predicts ℓ = 2.5 steps ahead (the lag) and κ = 3:
the command overshoots to the soft side, which the projection clips to c_min v, so the
damper sits at its soft end except around the zero crossings of v. Measured on the
default pod (docs/benchmarks.md, *Strong references*), this "predictive" policy beats the
plain law ``(c − b_s) v`` with its lag in the design model (``damper="law"``) by a third.

Cost (:class:`PreviewWeights`), per step
-----------------------------------------
``(y_Wk/a_ref)² + w_x (Δ/Δ_max)² + w_h ((z_p − z_t)/h_scale)² + w_u a²`` with ``y_Wk`` the
Wk filter's output for ``a_k`` (the square of what the evaluator's Wk RMS averages), Δ the
suspension travel and z_p − z_t the gap deviation at step k. It is ``|C_z X + D_z a|²``;
``Q = C_zᵀC_z``, ``S = C_zᵀD_z``, ``R = D_zᵀD_z``. The average cost of the optimal loop under
the disturbance model is ``σ_ω² G_ωᵀ P G_ω`` (``trace(P W)``, tests/baselines/test_preview_control.py).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hyperloop_env import plugins

from .base import Controller, EnvSpec, env_spec, find_core
from .preview_model import (  # noqa: F401 - the design model and its LQR, re-exported here
    DEFAULT_SOFT_DAMPING_N_S_PER_M,
    PreviewLQRDesign,
    PreviewModel,
    PreviewWeights,
    digital_weighting_ss,
    preview_corner_model,
    preview_lqr_design,
)

__all__ = [
    "PreviewWeights",
    "PreviewModel",
    "PreviewLQRDesign",
    "DEFAULT_PREVIEW_S",
    "DEFAULT_SOFT_DAMPING_N_S_PER_M",
    "digital_weighting_ss",
    "preview_corner_model",
    "preview_lqr_design",
    "PreviewLQR",
    "DEFAULT_DAMPER_LEAD_STEPS",
    "damper_lead_steps_for",
    "DEFAULT_DAMPER_OVERSHOOT",
    "PreviewStateFeedback",
    "lead_row",
    "preview_env_spec",
    "register",
]

#: guideway preview of the registered controllers [s] (the gain is nearly flat beyond 0.2 s)
DEFAULT_PREVIEW_S = 0.5
#: steps ahead at which the predictive damper reads the travel rate for the default damper (10 Hz: τ_d = 3.2
#: steps); the default (``damper_lead_steps=None``) scales it with the damper's time constant, so that a faster
#: damper is read less far ahead (a fixed 2.5 steps made preview_lqr and mpc worse as the damper's bandwidth
#: grew: 0.479 -> 0.506 m/s² from 10 to 100 Hz at 5 kN; scaled, 0.479 -> 0.458, the hardware study's check)
DEFAULT_DAMPER_LEAD_STEPS = 2.5
#: the damper bandwidth [Hz] DEFAULT_DAMPER_LEAD_STEPS was tuned for
LEAD_TUNED_DAMPER_BANDWIDTH_HZ = 10.0


def damper_lead_steps_for(damper_bandwidth_hz: float) -> float:
    """The default lead: :data:`DEFAULT_DAMPER_LEAD_STEPS` times the damper's time constant over the one it was
    tuned for (exactly 2.5 at 10 Hz)."""
    return DEFAULT_DAMPER_LEAD_STEPS * (LEAD_TUNED_DAMPER_BANDWIDTH_HZ / float(damper_bandwidth_hz))
#: κ of the predictive damper: how far its command overshoots to the soft side
DEFAULT_DAMPER_OVERSHOOT = 3.0


# ---------------------------------------------------------------------------
# The controller


def preview_env_spec(env) -> tuple[EnvSpec, int]:
    """:func:`baselines.controllers.env_spec` of ``env`` with the preview in the observation size.

    Returns ``(spec, preview_steps)``: ``spec.n_obs`` is the env's whole observation (the
    kernel's, then the preview), and the preview steps per corner that the env gives.
    """
    spec = env_spec(env)
    core = find_core(env)
    return dataclasses.replace(spec, n_obs=int(core.n_obs_env)), int(core.preview_steps)


def _check_number(cls, name, value, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0 or (
            positive and value == 0):
        raise ValueError(f"{cls}: {name} must be a finite number {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(value)


class PreviewStateFeedback(Controller):
    """Common machinery of the preview controllers: the observation as the design state X, the damper.

    ``observe="state"`` plus the env's preview. Per env and corner the controller keeps the
    Wk filter's state (driven by the body acceleration it reads off consecutive
    observations, ``(ż_s,k − ż_s,k−1)/h``, as the env reports it), the last ż_s, and (damper
    ``"law"``) the damper's realised command. All restart from rest at ``episode_start``
    (the envs start at equilibrium, the damper lag at 0). The LQR of the design model
    (``design``) is solved here; subclasses choose the actuator action
    (:meth:`_actuator_action`).

    Damper policies (``damper``)
        ``"predictive"`` (default): the design model has the fixed damper ``c v``; the command
        is ``clip(κ (c − b_s) v̂, ±F_d)`` with v̂ the travel rate that the LQR's closed loop
        ``(A − BK)^ℓ X`` predicts ``ℓ`` steps ahead (``damper_lead_steps`` ℓ = 2.5 at a 10 Hz damper,
        scaled with τ_d; fractional steps interpolated; ``damper_overshoot`` κ = 3). The lead makes up for the damper's
        lag (τ_d = 3.2 steps); κ > 1 overshoots to the soft side, which the projection clips
        to c_min v: the damper sits at its soft end except around the zero crossings of v,
        and c (1e4 N s/m, 2 c_min) is its effective mean in the model. The MPC uses the same
        law (the LQR's prediction timed it better than the MPC's own plan: 0.351 against
        0.365 m/s² Wk on 32 training seeds).
        With ``actuators="ideal"`` (no lag, no band) it is ``(c − b_s) v`` now: ℓ = 0, κ = 1.
        ``"law"``: the command ``(c − b_s) v`` now, its lag in the model (``damper_lag=True``
        of :func:`preview_corner_model`); the controller replays the env's lag on its own
        commands for the lag's state (exact: the env integrates the lag exactly).
    """

    OPTION_NAMES = ("preview_s", "damping_N_s_per_m", "damper", "damper_lead_steps", "damper_overshoot",
                    "acc_ref_m_s2", "travel_weight", "travel_limit_m", "gap_weight", "gap_scale_m", "effort_weight")

    def __init__(self, env, preview_s: float | None = None,
                 damping_N_s_per_m: float = DEFAULT_SOFT_DAMPING_N_S_PER_M, damper: str = "predictive",
                 damper_lead_steps: float | None = None,
                 damper_overshoot: float = DEFAULT_DAMPER_OVERSHOOT, **weights):
        cls = self.name
        spec, n_env = preview_env_spec(env)
        if spec.observe != "state":
            raise ValueError(f"{cls}: needs an env made with observe='state' (this env has observe={spec.observe!r})")
        super().__init__(spec)
        dt = spec.control_dt_s
        if preview_s is None:
            n_prev = n_env
        else:
            n_prev = int(round(_check_number(cls, "preview_s", preview_s) / dt))
        if n_prev > n_env:
            raise ValueError(f"{cls}: preview_s = {preview_s} s needs an env with at least that much preview "
                             f"(this env gives {n_env * dt:g} s: make it with preview_s={preview_s})")
        if damper not in ("predictive", "law"):
            raise ValueError(f"{cls}: damper must be 'predictive' or 'law', got {damper!r}")
        c = _check_number(cls, "damping_N_s_per_m", damping_N_s_per_m)
        if damper_lead_steps is None:
            damper_lead_steps = damper_lead_steps_for(spec.actuators.damper_bandwidth_hz)
        lead = _check_number(cls, "damper_lead_steps", damper_lead_steps)
        kappa = _check_number(cls, "damper_overshoot", damper_overshoot, positive=True)
        names = {f.name for f in dataclasses.fields(PreviewWeights)}
        unknown = sorted(set(weights) - names)
        if unknown:
            raise ValueError(f"{cls}: unknown option(s) {unknown}; accepted: {', '.join(self.OPTION_NAMES)}")
        if spec.actuators.mode != "physical":  # an ideal damper realises c v as asked: no lag, no band to clip
            lead, kappa = 0.0, 1.0
        t = spec.task
        w = dict(acc_ref_m_s2=t.acc_ref_m_s2, gap_weight=t.gap_weight, travel_limit_m=t.travel_limit_m,
                 gap_scale_m=spec.corner.equilibrium_gap_m - t.min_gap_m)
        w.update(weights)
        self.weights = PreviewWeights(**w)
        self.model = preview_corner_model(spec.corner, spec.actuators, dt, n_prev, self.weights, c,
                                          damper_lag=damper == "law")
        self.damper = damper
        self.preview_steps = n_prev
        self.preview_s = n_prev * dt
        self.observe = "state"
        # the observation layout this controller reads: the env's preview (it may use only the first n_prev)
        self.env_overrides = {"preview_s": n_env * dt}
        self.options = dict(dataclasses.asdict(self.weights), preview_s=self.preview_s, damping_N_s_per_m=c,
                            damper=damper, damper_lead_steps=lead, damper_overshoot=kappa)
        # observation indices: each corner's state block, then its preview (the first n_prev of the env's)
        self._blk = spec.block_indices()  # (n_c, 6): z_p, ż_p, z_s, ż_s, z_t, F_a
        base = spec.n_obs - spec.n_corners * n_env
        self._prev_idx = np.array([[base + ci * n_env + i for i in range(n_prev)] for ci in range(spec.n_corners)],
                                  dtype=np.int64).reshape(spec.n_corners, n_prev)
        m = self.model
        self._has_fa = "F_a" in m.mech_states
        self._has_ud = "u_d" in m.mech_states
        self._wk_A, self._wk_B, _, _ = digital_weighting_ss("wk", 1.0 / dt)
        tau_d = spec.actuators.damper_time_constant_s
        self._lag_decay = math.exp(-dt / tau_d) if tau_d > 0 else 0.0
        self._F_d = spec.damper_force_range_N
        b_s = spec.corner.secondary_damping_N_s_per_m
        self._damper_gain = (c - b_s) * (kappa if damper == "predictive" else 1.0)
        self.design = preview_lqr_design(m)
        self._K = self.design.K[0]
        v_row = np.zeros(m.n)
        v_row[[1, 3]] = [-1.0, 1.0]  # the travel rate ż_s − ż_p as a row over X
        # the damper reads v now ("law") or as the LQR's closed loop predicts it ℓ steps ahead ("predictive")
        self._v_damper = lead_row(v_row, m.A - m.B @ self.design.K, lead) if damper == "predictive" else v_row
        self._allocate(0)

    def _allocate(self, n):
        nc = self.spec.n_corners
        self._w = np.zeros((n, nc, self.model.n_filter))
        self._vs_prev = np.zeros((n, nc))
        self._ud = np.zeros((n, nc))

    def design_state(self, obs: np.ndarray, starts: np.ndarray | None = None) -> np.ndarray:
        """X of every env and corner, (N, n_corners, n), from observations (N, n_obs).

        Advances the controller's Wk filter by the body acceleration since the last call
        (``starts`` marks the envs whose observation begins an episode: their filter restarts).
        """
        blk = obs[:, self._blk]  # (N, n_c, 6)
        z_t, vs = blk[..., 4], blk[..., 3]
        a_prev = (vs - self._vs_prev) / self.control_dt_s
        self._w = self._w @ self._wk_A.T + a_prev[..., None] * self._wk_B
        if starts is not None and starts.any():
            self._w[starts] = 0.0
            self._ud[starts] = 0.0
        self._vs_prev = vs
        m = self.model
        X = np.empty(blk.shape[:2] + (m.n,))
        X[..., 0] = blk[..., 0] - z_t
        X[..., 1] = blk[..., 1]
        X[..., 2] = blk[..., 2] - z_t
        X[..., 3] = vs
        j = 4
        if self._has_fa:
            X[..., j] = blk[..., 5]
            j += 1
        if self._has_ud:
            X[..., j] = self._ud
        X[..., m.filter] = self._w
        if m.preview_steps:
            X[..., m.preview] = obs[:, self._prev_idx] - z_t[..., None]
        return X

    def feedback_terms(self) -> dict:
        """The numbers of this controller's step, for an exact re-implementation (ONNX export, analysis).

        Per env and corner, with ``b = obs[block_indices[c]]`` (z_p, ż_p, z_s, ż_s, z_t, F_a) and
        ``d = obs[preview_indices[c]]``; the state ``w`` (Wk filter), ``ż_s,prev`` and ``u_d`` start at 0::

            w   ← wk_A w + wk_B (ż_s − ż_s,prev)/control_dt_s     (w, u_d ← 0 at an episode's start)
            X   = [z_p − z_t, ż_p, z_s − z_t, ż_s, (F_a if has_fa), (u_d if has_ud), w, d − z_t]
                  (w at ``filter_slice``, d at ``preview_slice``)
            actuator action = −K · X (the subclass's law: :class:`PreviewLQR`'s; None for others)
            damper action a_d = clip(damper_gain (v_damper · X) / force_range_N, −1, 1)
            u_d ← a_d force_range_N + (u_d − a_d force_range_N) lag_decay,   ż_s,prev ← ż_s

        and the action ``clip([actuator, a_d])`` per corner.
        """
        m = self.model
        return {
            "control_dt_s": self.control_dt_s,
            "block_indices": self._blk.copy(),
            "preview_indices": self._prev_idx.copy(),
            "mech_states": tuple(m.mech_states),
            "has_fa": self._has_fa,
            "has_ud": self._has_ud,
            "filter_slice": (m.filter.start, m.filter.stop),
            "preview_slice": (m.preview.start, m.preview.stop),
            "wk_A": np.array(self._wk_A, dtype=float),
            "wk_B": np.array(self._wk_B, dtype=float).reshape(-1),
            "K": np.array(self._K, dtype=float) if isinstance(self, PreviewLQR) else None,
            "v_damper": np.array(self._v_damper, dtype=float),
            "damper_gain": float(self._damper_gain),
            "force_range_N": float(self._F_d),
            "lag_decay": float(self._lag_decay),
        }

    def _damper_action(self, v: np.ndarray) -> np.ndarray:
        """The damper command for travel rate(s) ``v`` (now or predicted), in action units; replays its lag."""
        a_d = np.clip(self._damper_gain * v / self._F_d, -1.0, 1.0)
        u_c = a_d * self._F_d
        self._ud = u_c + (self._ud - u_c) * self._lag_decay
        return a_d

    def _actuator_action(self, X: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """The actuator actions (N, n_c), before clipping, for the design states X (N, n_c, n)."""
        raise NotImplementedError

    def _compute(self, obs, starts):
        X = self.design_state(obs, starts)
        out = np.empty(X.shape[:2] + (2,))
        out[..., 0] = self._actuator_action(X)
        out[..., 1] = self._damper_action(X @ self._v_damper)
        return out.reshape(obs.shape[0], self.n_act)


def lead_row(row: np.ndarray, A_cl: np.ndarray, lead_steps: float) -> np.ndarray:
    """``row`` seen ``lead_steps`` ahead under ``X ← A_cl X``: ``row A_cl^ℓ``, fractional ℓ interpolated."""
    lo = int(math.floor(lead_steps))
    f = lead_steps - lo
    r = np.asarray(row, float)
    for _ in range(lo):
        r = r @ A_cl
    return r if f == 0 else (1.0 - f) * r + f * (r @ A_cl)


class PreviewLQR(PreviewStateFeedback):
    """Wk-weighted discrete LQR with guideway preview, per corner (module docstring).

    Needs ``observe="state"`` and the env's ``preview_s`` (``rollout`` builds it from
    ``observe`` and ``env_overrides``). The actuator action is ``clip(−K X)``; the damper
    follows :class:`PreviewStateFeedback`'s policy, its travel rate predicted by the
    closed loop ``(A − BK)^ℓ``. The same gain runs on each corner: at the default spacing
    L = 2√(I_θ/m) the pod's corners are the quarter suspension with m_s = m/2 (see
    :class:`baselines.LQRController`).

    Options: ``preview_s`` (default: all the env gives; at most that), the damper's
    (``damping_N_s_per_m``, ``damper``, ``damper_lead_steps``, ``damper_overshoot``) and
    the :class:`PreviewWeights` fields (``travel_limit_m`` and ``gap_scale_m`` default to
    the env's limits).

    >>> import gymnasium as gym, hyperloop_env
    >>> env = gym.make(hyperloop_env.POD_ID, observe="state", preview_s=0.5)
    >>> ctrl = PreviewLQR(env)
    >>> obs, _ = env.reset(seed=0)
    >>> action, _ = ctrl.predict(obs, episode_start=True)
    """

    name = "preview_lqr"

    def __init__(self, env, preview_s: float | None = None,
                 damping_N_s_per_m: float = DEFAULT_SOFT_DAMPING_N_S_PER_M, damper: str = "predictive",
                 damper_lead_steps: float | None = None,
                 damper_overshoot: float = DEFAULT_DAMPER_OVERSHOOT, **weights):
        super().__init__(env, preview_s, damping_N_s_per_m, damper, damper_lead_steps, damper_overshoot, **weights)

    @property
    def K(self) -> np.ndarray:
        return self.design.K

    @property
    def P(self) -> np.ndarray:
        return self.design.P

    def _actuator_action(self, X):
        return -(X @ self._K)


def register() -> None:
    """Register ``preview_lqr`` in :mod:`hyperloop_env.plugins` (``observe="state"``, 0.5 s of preview)."""
    def make_preview_lqr(env, **options):
        return PreviewLQR(env, **options)

    plugins.register_controller(
        "preview_lqr", make_preview_lqr, observe="state", env_overrides={"preview_s": DEFAULT_PREVIEW_S},
        description="Wk-weighted LQR with 0.5 s of guideway preview and a predictive soft damper (full state)")
