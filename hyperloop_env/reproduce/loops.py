"""The controlled results' loops, in the paper's setting (section 3, Fig. 14-16; section 4, Fig. 17-21).

The paper's env and controllers (:func:`make_paper_env`, :func:`make_paper_controller`),
the discrete closed loop of the sampled corner (:func:`sampled_closed_loop`,
:func:`closed_loop_track_response`), the continuous loop (:func:`continuous_closed_loop`),
one env episode (:func:`run_env_episode`), and the helpers the controlled sections share.
Controllers come by name from :mod:`hyperloop_env.plugins` (``baselines`` fills it), the
linear plant from :mod:`hyperloop_env.model.compensators`: nothing here imports the layers above.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from hyperloop_env.model import compensators
from hyperloop_env.model import physics
from hyperloop_env.model.params import ActuatorParams, QuarterParams
from hyperloop_env.reproduce.base import ReproConfig

# The paper's setting: ideal actuators (``ActuatorParams(mode="ideal")``), state
# observations (``observe="state"``), the lead compensator of eq. 20 / Table 3 fed the
# primary displacement z_p (eq. 18: "its reference input signal is a primary suspension
# displacement") and the PD of Table 4 fed the secondary displacement z_s, both as the
# baselines run them (:mod:`baselines.controllers`: Tustin at the 200 Hz control step,
# zero-order hold). Where the forces act is ours (docs/model.md, *Force placement*): the
# actuator and the damper push the primary with +F and the body with −F.
#
# Linear analysis (Fig. 14-16) uses the discrete closed loop of the sampled corner
# (:func:`hyperloop_env.model.compensators.sampled_plant` + :func:`hyperloop_env.model.compensators.close_loop`), which is
# the loop the linear QuarterSuspension env runs; the continuous loop with the continuous
# lead and PD (the paper's Simulink setting) is drawn alongside. Time simulations
# (Fig. 17-21) run the controllers' ``predict`` through the gymnasium envs.

#: the controllers of the controlled results, in the paper's order
CONTROLLED = ("passive", "lead", "lead_pd")
CONTROLLER_LABELS = {"passive": "passive", "lead": "lead on $z_p$ (eq. 20)", "lead_pd": "lead + PD (Tables 3, 4)"}
CONTROLLER_COLORS = {"passive": "C0", "lead": "C1", "lead_pd": "C2"}


def control_actuators(cfg: ReproConfig) -> ActuatorParams:
    """The paper's ideal actuators (``cfg.actuators`` with ``mode="ideal"``)."""
    return dataclasses.replace(cfg.actuators, mode="ideal")


def make_paper_env(cfg: ReproConfig, pod: bool = False, linear: bool = False, episode_s: float = 5.0,
                   scenario: str = "roughness", **env_kwargs):
    """A gymnasium env in the paper's setting: ideal actuators, exact state observations.

    QuarterSuspension-v1 (``linear`` selects eq. 9's magnetic spring) or HyperloopPod-v1,
    with ``cfg``'s parameters, speed and control step, and ``max_episode_steps`` matching
    ``episode_s``; ``env_kwargs`` go to ``gym.make``.
    """
    import gymnasium as gym

    import hyperloop_env

    n = int(round(episode_s / cfg.control_dt_s))
    kw = dict(actuators=control_actuators(cfg), observe="state", scenario=scenario, speed_m_s=cfg.speed_m_s,
              control_dt_s=cfg.control_dt_s, substeps=cfg.substeps, episode_s=episode_s, max_episode_steps=n)
    kw.update(env_kwargs)
    if pod:
        return gym.make(hyperloop_env.POD_ID, vehicle=cfg.vehicle, **kw)
    return gym.make(hyperloop_env.QUARTER_ID, quarter=cfg.quarter, linear=linear, **kw)


def make_paper_controller(name: str, env):
    """The controller ``name`` with the paper's measurement (the lead on z_p, the PD on z_s).

    Built through :func:`hyperloop_env.plugins.make_controller`, which ``baselines`` fills
    (``passive``, ``lead``, ``lead_pd``, ...) when a controller is first asked for.
    """
    from hyperloop_env import plugins

    return plugins.make_controller(name, env, **({"measurement": "z_p"} if name in ("lead", "lead_pd") else {}))


def _controller_map(ctrl) -> "Any":
    """A controller as a discrete map from its corner's observation block to ``[F_cmd, u_d]`` [N]."""
    import control

    if hasattr(ctrl, "output_map"):
        return ctrl.output_map()
    n = ctrl.spec.block_indices().shape[1]  # passive: the zero map
    return control.ss(np.zeros((0, 0)), np.zeros((0, n)), np.zeros((2, 0)), np.zeros((2, n)), ctrl.control_dt_s)


def sampled_closed_loop(ctrl, quarter: QuarterParams | None = None):
    """Discrete closed loop of a (possibly varied) linear corner with ``ctrl`` designed on the nominal one.

    Returns ``(closed_loop, plant)``; input z_t (held over the step), outputs the
    observation block then ``[F_cmd, u_d]`` (:func:`hyperloop_env.model.compensators.close_loop`). With
    ``quarter=None`` this is ``ctrl.closed_loop()``.
    """

    spec = ctrl.spec
    plant = compensators.sampled_plant(quarter or spec.corner, spec.actuators, spec.control_dt_s, spec.observe)
    return compensators.close_loop(plant, _controller_map(ctrl)), plant


def closed_loop_track_response(ctrl, f_hz, quarter: QuarterParams | None = None) -> np.ndarray:
    """Frequency response from the track to the body acceleration the env reports, with ``ctrl`` in the loop.

    For a track ``z_t(t) = e^{jωt}`` the sampled closed loop responds at the samples
    exactly as the discrete system ``X_{k+1} = A_cl X_k + b_cl(ω) e^{jωkT}`` evaluated at
    ``z = e^{jωT}``: :func:`sampled_closed_loop` with its z_t input column corrected from
    "held over the step" to the exact ``Γ(ω) = ∫_0^T e^{A(T−τ)} b_t e^{jωτ} dτ`` (A, b_t
    of eq. 10; the observed z_t at the sample is exact already). The env's body
    acceleration is the mean over each step, ``(ż_s,k+1 − ż_s,k)/T``, so the result is
    ``(1 − z⁻¹)/T · Ẑ̇_s(ω)`` [m/s² per m]. For the passive loop this equals the
    continuous ``s² G_s(jω)`` times ``e^{−jωT/2} sinc(fT)`` (the boxcar average); the
    held-input approximation would differ by up to 3 % at 30 Hz. Alias images of the
    track spectrum above the Nyquist frequency are not included (they are negligible:
    the body's response falls off as 1/f there).
    """
    spec = ctrl.spec
    q = quarter or spec.corner
    dt = spec.control_dt_s
    cl, plant = sampled_closed_loop(ctrl, q)
    A = np.asarray(cl.A)
    b_held = np.asarray(cl.B)[:, 0].astype(complex)
    lin = physics.quarter_state_space(q)
    A4, b_t = np.asarray(lin.A), np.asarray(lin.B)[:, 0]
    lam, V = np.linalg.eig(A4)
    c = np.linalg.solve(V, b_t)
    w = 2.0 * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
    jw = 1j * w[:, None]
    phi = (np.exp(lam * dt) - np.exp(jw * dt)) / (lam - jw)  # ∫_0^T e^{λ(T−τ)} e^{jωτ} dτ per eigenvalue
    gamma = (phi * c) @ V.T  # (F, 4)
    b = np.tile(b_held, (w.size, 1))
    b[:, :4] += gamma - np.asarray(plant.B)[:4, 0]
    z = np.exp(1j * w * dt)
    n = A.shape[0]
    X = np.linalg.solve(z[:, None, None] * np.eye(n) - A, b[:, :, None])[:, :, 0]
    return (1.0 - 1.0 / z) / dt * X[:, 3]


def continuous_closed_loop(name: str, q: QuarterParams, actuator_reaction: str = "body"):
    """The continuous loop: eq. 10 with the continuous lead on z_p and PD on z_s (paper section 3).

    Input z_t; outputs ``[z_p, z_s, z̈_s]``. ``actuator_reaction="ground"`` applies the
    actuator force to m_p alone (as eq. 18's inner loop, which has only m_p), a
    diagnostic of where the paper's and our results part; ``"body"`` is the env's placement.
    """
    import control

    lin = physics.quarter_state_space(q)
    A4, B4 = np.asarray(lin.A), np.asarray(lin.B)
    Bu = B4[:, 1:].copy()
    if actuator_reaction == "ground":
        Bu[3, 0] = 0.0
    elif actuator_reaction != "body":
        raise ValueError(f"actuator_reaction must be 'body' or 'ground', got {actuator_reaction!r}")
    zero = control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)))
    lead = control.ss(-compensators.lead_tf()) if name in ("lead", "lead_pd") else zero
    pd = control.ss(compensators.pd_tf()) if name == "lead_pd" else zero
    K = control.append(lead, pd)  # [z_p, z_s] -> [F_a, u_d]
    Ak, Bk, Ck, Dk = (np.asarray(m, dtype=float) for m in (K.A, K.B, K.C, K.D))
    nk = Ak.shape[0]
    Cy = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    A = np.block([[A4 + Bu @ Dk @ Cy, Bu @ Ck.reshape(2, nk)], [Bk.reshape(nk, 2) @ Cy, Ak]])
    B = np.vstack([B4[:, :1], np.zeros((nk, 1))])
    c_acc = np.hstack([A4[3] + Bu[3] @ Dk @ Cy, Bu[3] @ Ck.reshape(2, nk)])
    C = np.vstack([np.eye(4 + nk)[0], np.eye(4 + nk)[2], c_acc])
    return control.ss(A, B, C, np.zeros((3, 1)), inputs=["z_t"], outputs=["z_p", "z_s", "a_s"])


def run_env_episode(env, policy, track_profile, seed: int = 0) -> dict:
    """One episode of ``policy`` (SB3 ``predict``) on ``env`` over a given track; signal histories by name.

    ``track_profile=None``: the env draws its scenario's track from ``seed``.

    Per-corner arrays have shape (T, n_corners): ``z_p``, ``zdot_p``, ``z_s``, ``zdot_s``,
    ``z_t`` (the state observation), ``body_acc_m_s2`` (mean over each step),
    ``suspension_travel_m``, ``air_gap_m``, ``actuator_force_N``, ``damper_force_N``;
    ``pitch_rad`` (T,), ``action`` (T, n_act), ``t_s`` (T,), ``termination``.
    """
    core = env.unwrapped.core
    idx = np.array([[i * 6 + j for j in range(6)] for i in range(core.n_corners)])  # compensators.STATE_BLOCK
    obs, info = env.reset(seed=seed, options=None if track_profile is None else {"track": track_profile})
    keys = ("body_acc_m_s2", "suspension_travel_m", "air_gap_m", "actuator_force_N", "damper_force_N")
    hist = {k: [] for k in keys}
    obs_hist, act_hist, pitch = [], [], []
    start, termination = True, "time_limit"
    while True:
        action, _ = policy.predict(obs, episode_start=start)
        start = False
        obs, _, terminated, truncated, info = env.step(action)
        obs_hist.append(np.asarray(obs, dtype=float)[idx])
        act_hist.append(np.asarray(action, dtype=float))
        pitch.append(info["pitch_rad"])
        for k in keys:
            hist[k].append(info[k])
        if terminated or truncated:
            termination = info["termination"] if terminated else "time_limit"
            break
    o = np.array(obs_hist)  # (T, n_c, 6)
    out = {k: np.array(v) for k, v in hist.items()}
    for j, name in enumerate(("z_p", "zdot_p", "z_s", "zdot_s", "z_t", "actuator_obs_N")):
        out[name] = o[:, :, j]
    out["pitch_rad"] = np.array(pitch)
    out["action"] = np.array(act_hist)
    out["t_s"] = core.control_dt_s * np.arange(1, o.shape[0] + 1)
    out["termination"] = termination
    return out


def count_saturated_steps(rec: dict) -> int:
    """Steps where any action component was at the ±1 clip (the ideal damper's ±F_d range binds)."""
    return int(np.sum(np.any(np.abs(rec["action"]) >= 1.0 - 1e-6, axis=1)))


def format_s(x: float) -> str:
    return f"{x:.2f} s" if math.isfinite(x) else "not settled in the window"


def format_hz(x: float) -> str:
    return f"{x:.2f}" if math.isfinite(x) else "< 0.5 (fails at 0.5 Hz)"


def find_dominant_mode(A_discrete, dt_s: float) -> dict:
    """Largest-|z| eigenvalue of a discrete loop: |z|, its frequency [Hz] and damping ratio (via s = ln z / T)."""
    ev = np.linalg.eigvals(np.asarray(A_discrete))
    z = ev[np.argmax(np.abs(ev))]
    s = np.log(complex(z)) / dt_s
    return {"abs_z": float(abs(z)), "frequency_hz": float(abs(s.imag) / (2 * np.pi)),
            "damping_ratio": float(-s.real / abs(s)) if abs(s) > 0 else 1.0}


def percent_overshoot(y, final) -> float:
    """Overshoot above the steady state in % (0 for a response that never exceeds it)."""
    return float(max(0.0, 100.0 * (np.max(y) / final - 1.0)))
