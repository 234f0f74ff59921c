"""LQG: the LQR's gain on a steady-state Kalman filter of the env's own sensors.

The classical counterpart of a learned policy on ``observe="sensors"``: it gets
exactly the observation a sensor-based agent gets, and estimates the LQR's state
from it with a Kalman filter designed on the env's sensor model.

Sensor model (per corner, :class:`hyperloop_env.envs.pod.PodEnv`'s observation table)
------------------------------------------------------------------------------------
The filter reads the channels of :data:`KALMAN_CHANNELS`: the air-gap deviation
``z_p − z_t``, the suspension travel ``z_s − z_p`` and its rate ``ż_s − ż_p``, the body
and primary accelerations (the means over the last control step,
``(ż_k − ż_k−1)/dt``, as the env's averaging accelerometers report them) and, in
physical mode, the load cell's actuator force ``F_a``. Each carries the env's white
Gaussian noise, with the standard deviations the env itself uses (the env core's
``noise_std``, i.e. :func:`hyperloop_env.envs.tasks.sensor_noise_defaults` times the
``sensor_noise`` scale, or the given array), and the whole reading is
``sensor_delay_steps`` steps old: the model carries a delay line of the readings
(``d_1 … d_D``, ``d_1,k+1 = y_k``, the observation is ``d_D``), so that the filter's
estimate is of the current state. The channels it leaves out carry nothing more:
the body velocity estimates are the env's leaky integrals of the same noisy
accelerometer readings (a deterministic function of the observation history the
filter already reads), the speed deviation is the surge loop's, and the pod's pitch
rate couples the two corners, which the per-corner filter treats separately (see
below). In ideal mode the load cell reads the previous command, which the filter
knows.

Process noise: the track's vertical velocity under the corner, ż_t, which enters
the corner in the LQR's coordinates (:func:`baselines.design.corner_model`). For the
default roughness (eq. 17, ``Φ(Ω) = A/Ω²``, one-sided) the track's slope is white, so
ż_t is white noise of intensity ``q = π A V`` [m²/s] (``E[ż_t(t) ż_t(s)] = q δ(t − s)``;
``Var(z_t(t+τ) − z_t(t)) = q τ``); with ``roughness_form="eq16"`` the slope is not white
and ``q`` is its intensity at 4 Hz. The discrete process noise over one step is Van
Loan's exact ``∫ e^{Aτ} g q gᵀ e^{Aᵀτ} dτ``.

What the linear model leaves out. The actuator's saturation is no error: the filter
is driven by the clipped actions, which the env applies. The physical damper's
projection of its force ``b_s v + u_d`` onto ``[c_min v, c_max v]`` is: the tuned LQR
commands the damper freely and the band clips much of it, so the prediction adds the
projection's offset, evaluated on the estimate at four points of the step (the
relative velocity interpolated towards the linear prediction, the damper's command on
its lag), as a damper force held over the step. What remains of it, and the lift's
nonlinearity, enter the model as a white damper force of ``force_noise_N`` (300 N):
without it the filter would trust its force model over the accelerometers for the
velocities' increments, and a force error would integrate, unseen, into the common
velocity of the two bodies (the slowest mode of the estimation error, |λ| = 0.99988 at
200 Hz: the corner's absolute velocity is seen only through the accelerometers). On
the default pod, with an LQR of the tuned kind (``cost="wk"``, the damper's lag
modelled, ``damper_weight=0.03``; full state: Wk r.m.s. 0.744 m/s² over training seeds
0–9), the purely linear filter gave 1.51 and ended 4 of the 10 episodes, the
projection's offset alone 0.819, both 0.744 (for a force noise from 100 N to 3 kN alike).

Pod: at the default spacing L = 2√(I_θ/m) the corners decouple (the body's mass
matrix in the corner coordinates is diagonal, see :class:`baselines.controllers.LQRController`),
so the filter, like the LQR's gain, is designed per corner and runs on each corner's
channels. The front and rear corners see the same track L/V apart, and the pitch
rate measures the difference of the corners' body velocities; a joint filter could
use both, this one does not.

The filter is the steady-state (current-estimate) Kalman filter, ``ŝ_k = s⁻_k +
M (y_k − C s⁻_k)`` with ``s⁻_k = A ŝ_k−1 + B u_k−1``, M from the a-priori error
covariance ``P⁻`` of the filter Riccati equation (``control.dlqe``); ``P⁺ = (I − MC) P⁻``
is the error covariance of the estimate the gain acts on.
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import scipy.linalg

from hyperloop_env.envs import tasks
from hyperloop_env.model import track as trk

from . import design
from .base import DiscreteRealisation
from .controllers import CONTROLLERS, Controller, EnvSpec, lqr_design_for

__all__ = ["KALMAN_CHANNELS", "KalmanDesign", "DamperProjection", "track_velocity_intensity", "kalman_design",
           "LQGController"]

#: the sensor channels of one corner that the filter reads (observation labels, without the corner suffix)
KALMAN_CHANNELS = ("air_gap_deviation", "suspension_travel", "suspension_travel_rate", "body_acceleration",
                   "primary_acceleration", "actuator_force")
#: the frequency [Hz] at which a track spectrum whose slope is not white (eq. 16) is matched by white noise
MATCH_FREQUENCY_HZ = 4.0
#: where in the step (fractions of it) the damper's projection is evaluated for the filter's prediction
PROJECTION_POINTS = (0.125, 0.375, 0.625, 0.875)
#: std [N] of the unmodelled damper force in the filter's model (physical mode: the projection's residual)
DEFAULT_FORCE_NOISE_N = 300.0
#: the filter's noise std of a channel is at least this fraction of the env's default std (sensor_noise=0 included)
NOISE_FLOOR = 1e-3
#: measurement noise variance added to every channel (keeps R > 0)
MIN_NOISE_VARIANCE = 1e-18


def track_velocity_intensity(speed_m_s: float, roughness_A_m: float, form: str = "eq17") -> float:
    """Intensity q [m²/s] of the white track velocity ż_t that the roughness of ``form`` gives at ``speed_m_s``.

    ``q = π V Ω² Φ(Ω)`` (Φ one-sided, :func:`hyperloop_env.model.track.roughness_psd`), for eq. 17
    ``π A V`` at any Ω; for eq. 16 at Ω = 2π · 4 Hz / V.
    """
    omega = 2.0 * math.pi * MATCH_FREQUENCY_HZ / speed_m_s
    phi = float(trk.roughness_psd(omega, roughness_A_m, speed_m_s, form))
    return math.pi * speed_m_s * omega * omega * phi


@dataclasses.dataclass(frozen=True, eq=False)
class KalmanDesign:
    """A steady-state Kalman filter of one corner: ``s+ = A s + B u + ν``, ``y = C s + v``.

    ``cov ν = W``, ``cov v = V``; ``M`` the filter gain, ``P_prior`` and ``P_post`` the
    steady error covariances of ``s⁻_k`` and ``ŝ_k``. ``s = [ξ (the LQR's states),
    ż_s,prev, ż_p,prev, d_1 … d_D]``; the LQR's gain acts on the first :attr:`n_lqr` entries.
    """

    states: tuple
    channels: tuple
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    W: np.ndarray
    V: np.ndarray
    M: np.ndarray
    P_prior: np.ndarray
    P_post: np.ndarray
    n_lqr: int
    delay_steps: int
    track_velocity_intensity_m2_s: float
    damper_force_input: np.ndarray
    """(n,): the effect on ``s_k+1`` of a damper force offset [N] held over step k (the projection's correction)."""

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the estimate's error dynamics ``(I − MC) A`` (inside the unit circle)."""
        n = self.A.shape[0]
        return np.linalg.eigvals((np.eye(n) - self.M @ self.C) @ self.A)

    def predict(self, s_post, u_prev):
        """``s⁻_k = A ŝ_k−1 + B u_k−1`` on rows (…, n), (…, 2)."""
        return s_post @ self.A.T + u_prev @ self.B.T

    def update(self, prior, y):
        """``ŝ_k = s⁻_k + M (y_k − C s⁻_k)`` on rows (…, n), (…, n_y)."""
        return prior + (y - prior @ self.C.T) @ self.M.T

    def filter(self, s_post, u_prev, y):
        """One step of the linear filter: ``ŝ_k`` from ``ŝ_k−1``, ``u_k−1`` and ``y_k``."""
        return self.update(self.predict(s_post, u_prev), y)


def _process_noise(Ac, g, q, dt_s):
    """``∫₀ʰ e^{Aτ} g q gᵀ e^{Aᵀτ} dτ`` (Van Loan 1978)."""
    n = Ac.shape[0]
    Mv = np.zeros((2 * n, 2 * n))
    Mv[:n, :n] = -Ac
    Mv[:n, n:] = q * np.outer(g, g)
    Mv[n:, n:] = Ac.T
    E = scipy.linalg.expm(Mv * dt_s)
    W = E[n:, n:].T @ E[:n, n:]
    return 0.5 * (W + W.T)


def _damper_column(lqr: design.LQRDesign) -> np.ndarray:
    """How a damper force [N] enters the corner's mechanical states (the damper input's column / F_d)."""
    return lqr.continuous_B[:4, 1] / lqr.input_scale_N[1]


def kalman_design(lqr: design.LQRDesign, noise_std, delay_steps: int = 0,
                  track_velocity_intensity_m2_s: float = math.pi * 1e-6 * 150.0,
                  load_cell: bool | None = None, force_noise_N: float = 0.0) -> KalmanDesign:
    """The steady-state Kalman filter of one corner for the LQR design ``lqr``.

    Parameters
    ----------
    lqr
        The corner's LQR (:func:`baselines.design.lqr_design`): its discrete model
        (``A``, ``B``, including the damper's lag and the Wk filter states when it has
        them) and continuous corner give the filter's model.
    noise_std : array_like, shape (len(KALMAN_CHANNELS),)
        The noise standard deviations of the channels of :data:`KALMAN_CHANNELS` [SI].
    delay_steps
        The sensor delay [control steps].
    track_velocity_intensity_m2_s
        ``q`` of :func:`track_velocity_intensity` (default: eq. 17, A = 1e-6 m, 150 m/s).
    load_cell
        Whether the load cell's channel is read (default: when F_a is a state, physical mode).
    """
    if not (isinstance(delay_steps, (int, np.integer)) and delay_steps >= 0):
        raise ValueError(f"kalman_design: delay_steps must be an integer >= 0, got {delay_steps!r}")
    q = float(track_velocity_intensity_m2_s)
    if not (math.isfinite(q) and q >= 0):
        raise ValueError(f"kalman_design: the track velocity intensity must be >= 0, got {q!r}")
    std = np.asarray(noise_std, dtype=float).reshape(-1)
    if std.shape != (len(KALMAN_CHANNELS),) or np.any(std < 0) or not np.all(np.isfinite(std)):
        raise ValueError(f"kalman_design: noise_std must be {len(KALMAN_CHANNELS)} standard deviations >= 0 "
                         f"({', '.join(KALMAN_CHANNELS)}), got {noise_std!r}")
    has_fa = "F_a" in lqr.states
    load_cell = has_fa if load_cell is None else bool(load_cell)
    if load_cell and not has_fa:
        raise ValueError("kalman_design: the load cell reads the actuator's force, a state only in physical mode")
    h = lqr.dt_s
    Ac, g = lqr.continuous_A, lqr.track_velocity_input
    n0 = Ac.shape[0]
    nxi = lqr.A.shape[0]
    # process noise of the corner's states; the Wk states follow ż_s through the step-mean acceleration
    W0 = _process_noise(Ac, g, q, h)
    T = np.zeros((nxi, n0))
    T[:n0] = np.eye(n0)
    if lqr.n_wk:
        T[n0:, 3] = lqr.wk_filter[1] / h
    Wxi = T @ W0 @ T.T
    channels = KALMAN_CHANNELS if load_cell else KALMAN_CHANNELS[:-1]
    ny = len(channels)
    ps, pp = nxi, nxi + 1
    n = nxi + 2 + delay_steps * ny
    A = np.zeros((n, n))
    A[:nxi, :nxi] = lqr.A
    A[ps, 3] = 1.0  # ż_s,prev <- ż_s
    A[pp, 1] = 1.0  # ż_p,prev <- ż_p
    B = np.zeros((n, 2))
    B[:nxi] = lqr.B
    Cy = np.zeros((ny, n))
    Cy[0, 0] = 1.0  # h − h0 = z_p − z_t
    Cy[1, [0, 2]] = [-1.0, 1.0]  # z_s − z_p
    Cy[2, [1, 3]] = [-1.0, 1.0]  # ż_s − ż_p
    Cy[3, [3, ps]] = [1.0 / h, -1.0 / h]  # body acceleration, mean over the step
    Cy[4, [1, pp]] = [1.0 / h, -1.0 / h]  # primary acceleration
    if load_cell:
        Cy[5, lqr.states.index("F_a")] = 1.0
    if delay_steps:
        d0 = nxi + 2
        A[d0:d0 + ny] = Cy  # d_1,k+1 = y_k
        for j in range(1, delay_steps):
            A[d0 + j * ny:d0 + (j + 1) * ny, d0 + (j - 1) * ny:d0 + j * ny] = np.eye(ny)
        C = np.zeros((ny, n))
        C[:, d0 + (delay_steps - 1) * ny:d0 + delay_steps * ny] = np.eye(ny)
    else:
        C = Cy
    W = np.zeros((n, n))
    W[:nxi, :nxi] = Wxi
    # a damper force offset F held over the step: ZOH of the damper's force column (eq. 10: +F on the primary)
    b_f = np.zeros(n0)
    b_f[:4] = lqr.continuous_A[:4, lqr.lag_index] if lqr.lag_index is not None else _damper_column(lqr)
    Mz = np.zeros((n0 + 1, n0 + 1))
    Mz[:n0, :n0] = Ac
    Mz[:n0, n0] = b_f
    g0 = scipy.linalg.expm(Mz * h)[:n0, n0]
    gam = np.zeros(n)
    gam[:nxi] = T @ g0
    W += force_noise_N**2 * np.outer(gam, gam)  # unmodelled damper force, white, held over each step
    V = np.diag(np.square(std[:ny]) + MIN_NOISE_VARIANCE)
    _, P_prior, _ = control.dlqe(A, np.eye(n), C, W, V, method="scipy")
    P_prior = 0.5 * (P_prior + P_prior.T)
    S = C @ P_prior @ C.T + V
    M = np.linalg.solve(S, C @ P_prior).T
    P_post = (np.eye(n) - M @ C) @ P_prior
    states = tuple(lqr.states) + ("zdot_s_prev", "zdot_p_prev") + tuple(
        f"{c}_d{j + 1}" for j in range(delay_steps) for c in channels)
    return KalmanDesign(states=states, channels=channels, A=A, B=B, C=C, W=W, V=V, M=M, P_prior=P_prior,
                        P_post=0.5 * (P_post + P_post.T), n_lqr=nxi, delay_steps=int(delay_steps),
                        track_velocity_intensity_m2_s=q, damper_force_input=gam)


@dataclasses.dataclass(frozen=True)
class DamperProjection:
    """The physical damper's projection that :class:`LQGController` adds to its filter's prediction.

    Over a step, at the fractions ``points`` of it: the travel rate ``v`` interpolated between the
    estimate's and the prediction's, the damper's realised command ``u`` on its lag (``lag_index`` of
    the filter's state, relaxing to the command with the factors ``decay``; the command itself when
    ``lag_index`` is None), the force ``F = b_s v + u`` projected onto ``[c_min v, c_max v]``; the
    mean of ``proj(F) − F`` [N] times :attr:`KalmanDesign.damper_force_input` is added to the prediction.
    """

    damping_N_s_per_m: float
    min_damping_N_s_per_m: float
    max_damping_N_s_per_m: float
    lag_index: int | None
    decay: tuple
    force_range_N: float
    points: tuple = PROJECTION_POINTS


class LQGController(Controller):
    """LQR gain on a steady-state Kalman filter of the env's sensors (needs ``observe="sensors"``).

    Per corner: the filter of :func:`kalman_design` on the corner's channels
    (:data:`KALMAN_CHANNELS`, the env's noise standard deviations and sensor delay),
    driven by the clipped actions (what the env applies), and the action
    ``−K ξ̂`` with the LQR of :class:`baselines.controllers.LQRController` designed with
    the same options (``lqr_options``, the tuned ones in the benchmark's ``lqg``,
    see :mod:`baselines.tuning`). The filters start at rest at each episode's start
    (the envs start at equilibrium). ``process_noise_scale`` scales the track velocity
    intensity of the filter's model (1: the roughness the env draws).

    ``kalman`` is the corner's :class:`KalmanDesign`, ``design`` the LQR's.
    """

    name = "lqg"
    OPTION_NAMES = ("lqr_options", "process_noise_scale", "force_noise_N")

    def __init__(self, spec: EnvSpec, lqr_options: dict | None = None, process_noise_scale: float = 1.0,
                 force_noise_N: float | None = None):
        if spec.observe != "sensors":
            raise ValueError("lqg: the Kalman filter reads the env's sensors; it needs an env made with "
                             f"observe='sensors' (this env has observe={spec.observe!r})")
        super().__init__(spec)
        if lqr_options is not None and not isinstance(lqr_options, dict):
            raise ValueError(f"lqg: lqr_options must be a dict of LQRController options, got {lqr_options!r}")
        if isinstance(process_noise_scale, bool) or not isinstance(process_noise_scale, (int, float)) \
                or not (math.isfinite(process_noise_scale) and process_noise_scale > 0):
            raise ValueError(f"lqg: process_noise_scale must be a number > 0, got {process_noise_scale!r}")
        self.design, lqr_opts = lqr_design_for(spec, **(lqr_options or {}))
        q = process_noise_scale * track_velocity_intensity(spec.speed_m_s, spec.roughness_A_m, spec.roughness_form)
        names = [n for n, _ in spec.observation_labels]
        suffixes = ["_front", "_rear"] if spec.n_corners == 2 else [""]
        load_cell = "F_a" in self.design.states
        channels = KALMAN_CHANNELS if load_cell else KALMAN_CHANNELS[:-1]
        self._idx = np.array([[names.index(c + s) for c in channels] for s in suffixes], dtype=np.int64)
        noise = np.asarray(spec.noise_std, dtype=float)[self._idx]  # (n_corners, n_y)
        # noise-free (or nearly) sensors: a floor keeps the filter's Riccati equation well conditioned
        floor = NOISE_FLOOR * np.asarray(tasks.sensor_noise_defaults(spec.n_corners), dtype=float)[self._idx]
        noise = np.maximum(noise, floor)
        if not np.allclose(noise, noise[:1]):
            raise ValueError("lqg: the corners' sensors have different noise; the per-corner filter needs the same")
        std = np.append(noise[0], 0.0) if not load_cell else noise[0]
        if force_noise_N is None:
            force_noise_N = DEFAULT_FORCE_NOISE_N if spec.actuators.mode == "physical" else 0.0
        self.kalman = kalman_design(self.design, std, spec.sensor_delay_steps, q, load_cell=load_cell,
                                    force_noise_N=force_noise_N)
        self.options = dict(lqr_options=lqr_opts, process_noise_scale=float(process_noise_scale),
                            force_noise_N=float(force_noise_N))
        self._K = self.design.K
        act = spec.actuators
        # the physical damper's projection onto its dissipative band, which the linear model does not have
        self._projection = None
        if act.mode == "physical":
            lag = self.design.lag_index
            tau = act.damper_time_constant_s
            decay = [math.exp(-t * spec.control_dt_s / tau) if tau > 0 else 0.0 for t in PROJECTION_POINTS]
            self._projection = (spec.corner.secondary_damping_N_s_per_m, act.damper_min_N_s_per_m,
                                act.damper_max_N_s_per_m, lag, decay, act.damper_force_range_N)
        self._s = np.zeros((0, spec.n_corners, len(self.kalman.states)))
        self._u = np.zeros((0, spec.n_corners, 2))

    def _allocate(self, n):
        self._s = np.zeros((n, self.spec.n_corners, len(self.kalman.states)))
        self._u = np.zeros((n, self.spec.n_corners, 2))

    def _compute(self, obs, starts):
        if starts.any():
            self._s[starts] = 0.0
            self._u[starts] = 0.0
        y = obs[:, self._idx]  # (N, n_c, n_y)
        prior = self.kalman.predict(self._s, self._u)
        if self._projection is not None:
            prior += self._projection_offset(self._s, prior, self._u)[..., None] * self.kalman.damper_force_input
        self._s = self.kalman.update(prior, y)
        u = -(self._s[..., :self.kalman.n_lqr] @ self._K.T)
        self._u = np.clip(u, -1.0, 1.0)
        return u.reshape(obs.shape[0], self.n_act)

    def _projection_offset(self, s_post, prior, u_prev):
        """The force [N] by which the env's projected damper differs from the linear model's over the step.

        At the step's middle: the relative velocity midway between the estimate and the
        prediction, the damper's realised command on its lag (or the command, when the
        design has no lag state). ``F = b_s v + u_d`` is projected onto ``[c_min v, c_max v]``.
        """
        b_s, c_min, c_max, lag, decay, f_d = self._projection
        v0 = s_post[..., 3] - s_post[..., 1]
        v1 = prior[..., 3] - prior[..., 1]
        u_c = u_prev[..., 1] * f_d
        out = np.zeros_like(v0)
        for t, a in zip(PROJECTION_POINTS, decay):  # the mean over the step of the projection's offset
            v = v0 + t * (v1 - v0)
            u = u_c + (s_post[..., lag] - u_c) * a if lag is not None else u_c
            f = b_s * v + u
            lo, hi = c_min * v, c_max * v
            out += np.clip(f, np.minimum(lo, hi), np.maximum(lo, hi)) - f
        return out / len(PROJECTION_POINTS)

    @property
    def channel_indices(self) -> np.ndarray:
        """The observation indices the filter reads, (n_corners, len(kalman.channels))."""
        return self._idx.copy()

    @property
    def damper_projection(self) -> DamperProjection | None:
        """The damper's projection in the filter's prediction (physical actuators), None without one."""
        if self._projection is None:
            return None
        b_s, c_min, c_max, lag, decay, f_d = self._projection
        return DamperProjection(float(b_s), float(c_min), float(c_max), None if lag is None else int(lag),
                                tuple(float(a) for a in decay), float(f_d))

    def discrete_realisation(self) -> DiscreteRealisation:
        """The filter and gain as a :class:`~baselines.base.DiscreteRealisation` of state ``[ŝ_k−1, clip(u_k−1)]``.

        ``ŝ_k = G (A ŝ_k−1 + B u_k−1) + M y_k`` with ``G = I − M C``, ``u_k = −K ŝ_k``: measurements ``y`` (the
        channels :attr:`channel_indices`, ``S = I``), at rest at the start. Exact with ideal actuators; with
        the physical damper (:attr:`damper_projection` not None) it leaves out the projection's correction of
        the prediction (``exact=False``): the linear filter the design assumes.
        """
        k = self.kalman
        n, ny = k.A.shape[0], k.C.shape[0]
        G = np.eye(n) - k.M @ k.C
        Kp = np.zeros((2, n))
        Kp[:, :k.n_lqr] = self._K
        A = np.zeros((n + 2, n + 2))
        A[:n, :n], A[:n, n:] = G @ k.A, G @ k.B
        B = np.zeros((n + 2, ny))
        B[:n] = k.M
        C = -Kp @ A[:n]
        F = np.zeros((n + 2, 2))
        F[n:] = np.eye(2)
        return DiscreteRealisation(A, B, C, -Kp @ k.M, F, np.zeros((n + 2, ny)), np.eye(ny), self._idx.copy(),
                                   self.control_dt_s, tuple(k.channels), exact=self._projection is None)

    @property
    def filter_state(self) -> np.ndarray:
        """Copy of the per-env estimates ŝ, shape (N, n_corners, n_s)."""
        return self._s.copy()

    def estimate(self) -> np.ndarray:
        """The LQR's states as estimated after the last call, shape (N, n_corners, len(design.states))."""
        return self._s[..., :self.kalman.n_lqr].copy()


CONTROLLERS["lqg"] = LQGController
