"""Realising a clairvoyant plan on the nonlinear env: open loop, and closed loop on the deviation from it.

:func:`replay` plays a plan's actions open loop; :func:`replay_closed_loop` plays
``a = a_plan − K (X − X_plan)`` on the actuators (the dampers keep the planned commands), X formed
from the env's exact-state observation and K the discrete LQR gain of :func:`tracking_gain` on the
clairvoyant's own model (:class:`~baselines.clairvoyant.qp.ClairvoyantModel`);
:func:`hindsight_replay` plays every chain of a sequential result at each feedback of
:data:`REPLAY_GAINS` and keeps the best realised Wk. Why the loop is closed and what it reaches:
:mod:`baselines.clairvoyant` ("Realising the plan on the nonlinear env").
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..preview_model import digital_weighting_ss
from .qp import ClairvoyantModel, ClairvoyantResult

__all__ = ["replay", "tracking_gain", "replay_closed_loop", "REPLAY_GAINS", "hindsight_replay"]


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
