"""Stepped-sine frequency response of any controller on the nonlinear pod, all frequencies in one vector env.

Each pod of a native vector env runs on a guideway that is one sine of its own frequency
(``reset(options={"tracks": [...]})``, :func:`hyperloop_env.model.track.sines`: the wavelength
``V/f``, so the front corner meets it first and the rear ``L/V`` later, as on a real track). After
``settle_s`` the last whole number of periods that fits in ``window_s`` is fitted, per output, by least
squares on the pod's own track phase ``θ_k = 2π x_k/λ`` (``x_k`` its position at the sample: a speed
that wanders a little moves the phase with it): a constant, a linear drift, and the harmonics 1..5.
The fundamental over the input's (the elevation under the centre of mass, ``A sin θ``) is the
transmissibility; ``thd = √(Σ_{h=2..5} |Y_h|²)/|Y_1|`` over the harmonics below the control Nyquist
frequency is its harmonic distortion (0 for a linear loop).

The sensors are read without noise by default (``sensor_noise=0`` over the controller's env: the
controller is built, and its filters designed, for the env as given, then run noise-free so the
response is deterministic). Accelerations are the env's: the step means of its averaging
accelerometers (−0.9 dB and −45° at 50 Hz against the instantaneous value, the same in
:mod:`hyperloop_env.analysis.linear`).
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np

from hyperloop_env.analysis.linear import LINEAR_OUTPUTS
from hyperloop_env.model import track as trk

__all__ = ["SweepPlan", "plan_sweep", "fit_harmonics", "run_sweep", "SweepResult", "N_HARMONICS",
           "DEFAULT_AMPLITUDE_M", "DEFAULT_F_MIN_HZ", "DEFAULT_F_MAX_HZ", "MAX_FREQUENCIES", "MAX_SWEEP_SAMPLES"]

#: harmonics fitted (the fundamental and 2..5 for the distortion)
N_HARMONICS = 5
#: guideway amplitude [m]: 0.1 mm, where the lift's exponential is linear to 1 % (α A = 0.010)
DEFAULT_AMPLITUDE_M = 1e-4
DEFAULT_F_MIN_HZ = 0.1
DEFAULT_F_MAX_HZ = 50.0
#: the most frequencies of one sweep (pods of one vector env)
MAX_FREQUENCIES = 400
#: the most pod-steps of one sweep (frequencies x steps; each keeps 9 float64 signals: 4e6 is about 300 MB)
MAX_SWEEP_SAMPLES = 4_000_000


@dataclasses.dataclass(frozen=True)
class SweepPlan:
    """The frequencies of a sweep (each a whole number of periods in its window) and its timing."""

    frequencies_hz: np.ndarray
    cycles: np.ndarray
    window_steps: np.ndarray
    amplitude_m: float
    settle_s: float
    window_s: float
    control_dt_s: float

    @property
    def episode_steps(self) -> int:
        return round(self.settle_s / self.control_dt_s) + int(self.window_steps.max())


def plan_sweep(f_min_hz: float = DEFAULT_F_MIN_HZ, f_max_hz: float = DEFAULT_F_MAX_HZ, n: int = 30,
               amplitude_m: float = DEFAULT_AMPLITUDE_M, control_dt_s: float = 0.005, window_s: float = 10.0,
               settle_s: float = 3.0) -> SweepPlan:
    """``n`` log-spaced frequencies, each moved (by less than half a sample of its window) to a whole
    number of periods ``n_i = max(1, ⌊f_i window_s⌋)`` in ``N_i`` samples: ``f_i = n_i/(N_i dt)``."""
    nyq = 0.5 / control_dt_s
    if not (0 < f_min_hz < f_max_hz < nyq):
        raise ValueError(f"need 0 < f_min < f_max < the control Nyquist {nyq:g} Hz, got {f_min_hz}, {f_max_hz}")
    if not (2 <= n <= MAX_FREQUENCIES):
        raise ValueError(f"the number of frequencies must be 2 to {MAX_FREQUENCIES}, got {n}")
    if not (amplitude_m > 0 and math.isfinite(amplitude_m)):
        raise ValueError(f"amplitude_m must be > 0, got {amplitude_m!r}")
    if window_s * f_min_hz < 1.0 - 1e-9:
        raise ValueError(f"window_s = {window_s} s holds less than one period of f_min = {f_min_hz} Hz")
    f = np.geomspace(f_min_hz, f_max_hz, n)
    cycles = np.maximum(1, np.floor(f * window_s + 1e-9)).astype(int)
    steps = np.round(cycles / (f * control_dt_s)).astype(int)
    f = cycles / (steps * control_dt_s)
    plan = SweepPlan(f, cycles, steps, float(amplitude_m), float(settle_s), float(window_s), float(control_dt_s))
    if plan.episode_steps * n > MAX_SWEEP_SAMPLES:
        raise ValueError(f"{n} frequencies x {plan.episode_steps:,} steps ({settle_s:g} s settle + {window_s:g} s window) "
                         f"is {plan.episode_steps * n:,} pod-steps, above the limit of {MAX_SWEEP_SAMPLES:,} (the sweep "
                         "keeps every step's signals): fewer frequencies or a shorter window")
    return plan


def fit_harmonics(y: np.ndarray, theta: np.ndarray, n_harmonics: int = N_HARMONICS) -> np.ndarray:
    """Least-squares phasors ``Y_h`` of ``y ≈ c0 + c1 t + Σ_h Re(Y_h e^{jhθ})``.

    ``y``: (N, m) samples of m signals, ``theta``: (N,) phase. Returns (n_harmonics, m) complex.
    """
    N = theta.shape[0]
    cols = [np.ones(N), np.linspace(-1.0, 1.0, N)]
    for h in range(1, n_harmonics + 1):
        cols += [np.cos(h * theta), np.sin(h * theta)]
    X = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    a = coef[2::2]
    b = coef[3::2]
    return a - 1j * b  # a cos + b sin = Re((a − jb) e^{jθ})


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """Transmissibility (complex, per metre of the elevation under the centre of mass) and distortion."""

    frequencies_hz: np.ndarray
    outputs: tuple
    response: np.ndarray
    """(n_freq, n_outputs) complex [output unit per m]"""
    thd: np.ndarray
    """(n_freq, n_outputs)"""
    amplitude_m: float
    terminated: np.ndarray
    """(n_freq,) bool: the episode ended early (contact, travel, pitch): that frequency's fit is void"""
    harmonics_used: np.ndarray
    """(n_freq,) the harmonics 2..k below the Nyquist frequency that the distortion counts"""


def sweep_env_kwargs(env_kwargs: dict, plan: SweepPlan, sensor_noise: float | None = 0.0) -> dict:
    """The sweep env's arguments: the given ones, the sweep's length, noise-free sensors (by default)."""
    kw = dict(env_kwargs)
    kw["episode_s"] = plan.episode_steps * plan.control_dt_s
    kw["control_dt_s"] = plan.control_dt_s
    if sensor_noise is not None:
        kw["sensor_noise"] = sensor_noise
    return kw


def run_sweep(policy, env_id: str, env_kwargs: dict, plan: SweepPlan, sensor_noise: float | None = 0.0) -> SweepResult:
    """Drive ``policy`` (SB3's ``predict``) on the plan's sines, all frequencies side by side; fit them.

    ``env_kwargs``: the env the policy was built for, with its observation mode and overrides
    (``observe``, ``preview_s``) already in; the sweep adds its length and (``sensor_noise``) the noise.
    """
    kw = sweep_env_kwargs(env_kwargs, plan, sensor_noise)
    nf = plan.frequencies_hz.size
    venv = gym.make_vec(env_id, num_envs=nf, vectorization_mode="vector_entry_point",
                        max_episode_steps=plan.episode_steps, **kw)
    try:
        core = venv.unwrapped.core
        if core.n_corners != 2:
            raise ValueError(f"the frequency analysis is for the pod (HyperloopPod); {env_id} has one corner")
        speed = float(core.speed0)
        tracks = [trk.sines([plan.amplitude_m], [f], speed_m_s=speed) for f in plan.frequencies_hz]
        obs, info = venv.reset(seed=list(range(nf)), options={"tracks": tracks})
        T = plan.episode_steps
        sig = {k: np.zeros((T, nf, 2)) for k in ("body_acc_m_s2", "suspension_travel_m", "air_gap_m",
                                                  "actuator_force_N")}
        pos = np.zeros((T, nf))
        alive = np.ones(nf, dtype=bool)
        start = np.ones(nf, dtype=bool)
        if hasattr(policy, "reset"):
            policy.reset()
        state = None
        for t in range(T):
            action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
            start = np.zeros(nf, dtype=bool)
            obs, _, term, trunc, info = venv.step(np.asarray(action, dtype=np.float32).reshape(nf, -1))
            for k, buf in sig.items():
                buf[t] = info[k]
            pos[t] = info["position_m"]
            if t < T - 1:
                alive &= ~(term | trunc)
        L = float(core.vehicle.spacing_m)
    finally:
        venv.close()
    response = np.full((nf, len(LINEAR_OUTPUTS)), np.nan + 0j)
    thd = np.full((nf, len(LINEAR_OUTPUTS)), np.nan)
    nyq = 0.5 / plan.control_dt_s
    used = np.zeros(nf, dtype=int)
    for i, f in enumerate(plan.frequencies_hz):
        if not alive[i]:
            continue
        N = int(plan.window_steps[i])
        sl = slice(T - N, T)
        lam = speed / f
        theta = 2 * np.pi * pos[sl, i] / lam
        acc = sig["body_acc_m_s2"][sl, i]
        cols = np.stack([0.5 * (acc[:, 0] + acc[:, 1]), (acc[:, 0] - acc[:, 1]) / L, acc[:, 0], acc[:, 1],
                         sig["suspension_travel_m"][sl, i, 0], sig["suspension_travel_m"][sl, i, 1],
                         sig["air_gap_m"][sl, i, 0], sig["air_gap_m"][sl, i, 1],
                         sig["actuator_force_N"][sl, i, 0], sig["actuator_force_N"][sl, i, 1]], axis=1)
        # only the harmonics below the Nyquist frequency: those above alias onto the fundamental
        k = int(max(1, min(N_HARMONICS, math.floor((nyq * (1 - 1e-9)) / f))))
        used[i] = k
        Y = fit_harmonics(cols, theta, k)
        # the input: A sin θ = Re(−jA e^{jθ})
        response[i] = Y[0] / (-1j * plan.amplitude_m)
        with np.errstate(divide="ignore", invalid="ignore"):
            thd[i] = np.sqrt(np.sum(np.abs(Y[1:k]) ** 2, axis=0)) / np.abs(Y[0]) if k >= 2 else np.nan
    return SweepResult(plan.frequencies_hz.copy(), LINEAR_OUTPUTS, response, thd, plan.amplitude_m, ~alive, used)
