"""What an env accepts: scenarios, the task's reward weights and episode-end limits, speed profiles, sizes.

The arguments of :class:`~hyperloop_env.envs.core.SuspensionCore` that are checked or
derived before it builds anything: the track scenarios (:data:`SCENARIOS`), the reward
weights and episode-end limits (:class:`TaskConfig`, :func:`max_gap_m`), the speed
reference (:func:`make_speed_profile`) and the acceleration it may ask of the pod
(:func:`max_acceleration_m_s2`), and the limits on the preview, the track, the episode
length and the integration step. Re-exported by :mod:`hyperloop_env.envs.core`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from hyperloop_env.model.params import QuarterParams, VehicleParams

SCENARIOS = ("roughness", "bump_5mm", "step_1mm", "white_noise_1mm", "combined_sines")

#: |pitch| [rad] that ends the episode: 2°, where the corners sit ±11 mm (a third of the nominal gap) from the
#: body centre's height: gross rotation, outside the small-angle corner kinematics (docs/model.md, Episode end)
MAX_PITCH_RAD = math.radians(2.0)
#: reward per control step left in the episode, charged when it terminates early (tasks module docstring)
TERMINATION_PENALTY = 50.0
#: the lift law's range: the air gap may exceed h0 by 2 ln(10)/α (44 mm for Table 1), where the lift and the
#: magnetic stiffness (eq. 1a, 9) have fallen to 1 % of their values at h0: the corner has lifted off its
#: magnetic spring (the passive pod reaches ~68 mm at worst on nominal roughness; docs/model.md, Episode end)
GAP_RANGE_DECADES = 2.0

#: the largest reward weight (w_u, w_x, w_h, w_d) and termination penalty c_T accepted: 2e4x the default c_T.
#: c_T x MAX_EPISODE_STEPS is then 1e13 and every weighted term (a squared ratio of bounded signals) stays far
#: inside float32's 3.4e38, which the SB3 adapter hands out, so no reward can overflow to -inf
MAX_REWARD_WEIGHT = 1e6
#: the smallest a_ref [m/s^2] and travel limit [m] accepted: they divide the comfort and travel terms, and
#: (a / a_ref)^2 with a_ref = 1e-300 overflows at any nonzero acceleration
MIN_ACC_REF_M_S2 = 1e-6
MIN_TRAVEL_LIMIT_M = 1e-6
#: the smallest margin h0 − min_gap_m [m] accepted: it divides the gap term as the travel limit divides the travel term
MIN_GAP_MARGIN_M = 1e-6
#: the largest |pitch| limit [rad]: 90 deg, where the pod stands on its end (the model's corner kinematics are
#: small-angle; max_acceleration_m_s2 grows with this limit)
MAX_PITCH_LIMIT_RAD = math.pi / 2


def is_number(v) -> bool:
    """A real number: an int, a float or a numpy scalar of either; never a bool (``True`` is not 1 here)."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def is_integer(v) -> bool:
    """An int or a numpy integer; never a bool."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _bool_note(v) -> str:
    return " (a bool is not a number)" if isinstance(v, (bool, np.bool_)) else ""


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Reward weights and episode-end limits (see :mod:`hyperloop_env.envs.tasks`)."""

    acc_ref_m_s2: float = 1.0
    effort_weight: float = 0.01
    travel_weight: float = 0.1
    gap_weight: float = 0.1
    travel_limit_m: float = 0.04
    min_gap_m: float = 0.005
    weighting: str = "none"  # "none" or "wk"
    damper_weight: float = 0.0  # on the damper command, (a_damp)²; 0: the damper is free, as in the paper
    max_gap_m: float | None = None  # None: h0 + 2 ln(10)/α (docs/model.md, Episode end)
    max_pitch_rad: float = MAX_PITCH_RAD
    termination_penalty: float = TERMINATION_PENALTY
    cost_travel_m: float = 0.03
    cost_gap_deviation_m: float = 0.02

    def __post_init__(self):
        for name in ("max_gap_m",):
            v = getattr(self, name)
            if v is not None and not (is_number(v) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be None or a positive finite number [m], got {v!r}{_bool_note(v)}")
        for name in ("acc_ref_m_s2", "travel_limit_m", "min_gap_m", "max_pitch_rad", "cost_travel_m",
                     "cost_gap_deviation_m"):
            v = getattr(self, name)
            if not (is_number(v) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}{_bool_note(v)}")
        for name, floor in (("acc_ref_m_s2", MIN_ACC_REF_M_S2), ("travel_limit_m", MIN_TRAVEL_LIMIT_M)):
            v = getattr(self, name)
            if v < floor:
                raise ValueError(f"{name} = {v!r} is below the limit of {floor:g}: it divides a reward term, "
                                 "which would overflow to -inf")
        if self.max_pitch_rad > MAX_PITCH_LIMIT_RAD:
            raise ValueError(f"max_pitch_rad = {self.max_pitch_rad!r} is above the limit of {MAX_PITCH_LIMIT_RAD:.6g} "
                             "rad (90°: the pod on its end)")
        for name in ("effort_weight", "travel_weight", "gap_weight", "damper_weight", "termination_penalty"):
            v = getattr(self, name)
            if not (is_number(v) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}{_bool_note(v)}")
            if v > MAX_REWARD_WEIGHT:
                raise ValueError(f"{name} = {v!r} is above the limit of {MAX_REWARD_WEIGHT:g}, so that no reward "
                                 f"can overflow (c_T x {MAX_EPISODE_STEPS:,} steps and each weighted term stay "
                                 "finite in float32)")
        if self.weighting not in ("none", "wk"):
            raise ValueError(f"reward_weighting must be 'none' or 'wk', got {self.weighting!r}")


#: the most (time, speed) points of a piecewise-linear speed profile (the env samples it at 400 times)
MAX_SPEED_PROFILE_POINTS = 100_000


def make_speed_profile(speed_m_s: float, speed_profile) -> Callable[[float], tuple[float, float]]:
    """Speed reference ``t -> (V_ref, dV_ref/dt)``.

    ``speed_profile`` is None (constant ``speed_m_s``), a pair ``(times_s, speeds_m_s)``
    (piecewise linear, held after the last point, extended back to t = 0 along its first
    segment; at most :data:`MAX_SPEED_PROFILE_POINTS` points, and positive at t = 0 and at
    every point, hence over the whole episode), or a callable ``t -> V`` (checked where it
    is called).
    """
    if speed_profile is None:
        v = float(speed_m_s)
        return None, v
    if callable(speed_profile):
        fn = speed_profile

        def value(t):
            try:
                v = fn(t)
                if isinstance(v, (bool, np.bool_)):
                    raise TypeError(f"got {v!r} (a bool is not a number)")
                v = float(v)
            except (TypeError, ValueError) as e:
                raise ValueError(f"speed_profile({t:g}) must return a speed in m/s (a number): {e}") from None
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"speed_profile({t:g}) returned {v!r}: speeds must be positive and finite [m/s]")
            return v

        def prof(t, h=1e-4):
            return value(t), (value(t + h) - value(max(t - h, 0.0))) / (t + h - max(t - h, 0.0))

        return prof, value(0.0)
    try:
        times, speeds = (np.asarray(a) for a in speed_profile)
        if times.dtype.kind not in "iuf" or speeds.dtype.kind not in "iuf":  # no bools, strings or objects
            raise TypeError
    except (TypeError, ValueError):
        raise ValueError("speed_profile must be None, a callable t -> V [m/s] or (times_s, speeds_m_s), "
                         f"got {speed_profile!r}") from None
    if max(times.size, speeds.size) > MAX_SPEED_PROFILE_POINTS:
        raise ValueError(f"speed_profile has {max(times.size, speeds.size):,} points, above the limit of "
                         f"{MAX_SPEED_PROFILE_POINTS:,}")
    times, speeds = times.astype(float), speeds.astype(float)
    if not np.all(np.isfinite(times)):
        raise ValueError(f"speed_profile times must be finite, got {times}")
    if times.ndim != 1 or times.shape != speeds.shape or times.size < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("speed_profile must be (times_s, speeds_m_s): 1-D, same length >= 2, increasing times")
    if np.any(speeds <= 0) or not np.all(np.isfinite(speeds)):
        raise ValueError(f"speed_profile speeds must be positive and finite, got {speeds}")
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        slopes = np.diff(speeds) / np.diff(times)
    if not np.all(np.isfinite(slopes)):
        raise ValueError(f"speed_profile changes speed at a non-finite rate between its points (slopes {slopes} "
                         "m/s²): space its times further apart")

    def prof(t):
        if t >= times[-1]:
            return float(speeds[-1]), 0.0
        i = max(int(np.searchsorted(times, t, side="right")) - 1, 0)
        return float(speeds[i] + slopes[i] * (t - times[i])), float(slopes[i])

    if times[0] > 0:  # before its first point the profile follows its first segment back to t = 0
        with np.errstate(over="ignore", invalid="ignore"):
            v0 = prof(0.0)[0]
        if not (math.isfinite(v0) and v0 > 0):
            raise ValueError(
                f"speed_profile starts at t = {times[0]:g} s and is extrapolated back to t = 0 along its first "
                f"segment ({slopes[0]:.4g} m/s²), to V(0) = {v0:.4g} m/s: the speed must be positive and finite "
                "over the whole episode; add a point at t = 0")
    return prof, float(speeds[0])


def max_gap_m(q: QuarterParams) -> float:
    """Default maximum air gap [m] of corner ``q``: h0 + 2 ln(10)/α (80 mm for Table 1)."""
    return q.equilibrium_gap_m + GAP_RANGE_DECADES * math.log(10.0) / q.levitation.decay_rate_per_m


#: share of the pitch and gap limits a speed profile's quasi-static pitch may use (the rest is left to the
#: dynamic overshoot and the track's roughness; see max_acceleration_m_s2)
ACCELERATION_RESERVE = 0.2


def max_acceleration_m_s2(vehicle: VehicleParams, q: QuarterParams, max_gap: float,
                          max_pitch_rad: float = MAX_PITCH_RAD) -> float:
    """The largest speed-profile acceleration [m/s²] the pod accepts (docs/model.md, Episode end).

    Thrust (or braking) m·a acts H below the centre of mass and pitches the pod against
    its two corners at ±L/2, each k_s and k_m* in series (k_c): quasi-statically
    ``θ = H m a / (2 k_c (L/2)²)``, and each primary's gap changes by ``H m a / (k_m* L)``.
    A step in acceleration overshoots that on the lightly damped pitch mode, the track's
    roughness needs room of its own (the passive pod pitches by up to ~0.6° and its gaps
    swing from ~20 to ~68 mm on nominal roughness at constant speed), and accelerating
    pitches the pod more than the quasi-static figure (measured: about 4x at the limit,
    braking about 2x), so the limit keeps 2x the quasi-static pitch within a fifth of
    ``max_pitch_rad`` and 2x the gap change within a fifth of the margin ``max_gap − h0``,
    whichever binds (the pitch, at Table 2: 0.345 m/s²). At that rate the passive pod
    peaked at 1.67° (accelerating) and 0.88° (braking) over 64 held-out roughness seeds,
    and ended no episode (tests/envs/test_env_dynamics.py).
    """
    H = vehicle.drag_lever_arm_m
    if H <= 0.0:
        return math.inf
    k_m = q.magnetic_stiffness_N_per_m
    k_s = q.secondary_stiffness_N_per_m
    k_c = k_s * k_m / (k_s + k_m)
    L2 = 0.5 * vehicle.spacing_m
    m = vehicle.body_mass_kg
    a_pitch = ACCELERATION_RESERVE * max_pitch_rad * 2.0 * k_c * L2 * L2 / (2.0 * H * m)
    a_gap = ACCELERATION_RESERVE * (max_gap - q.equilibrium_gap_m) * k_m * vehicle.spacing_m / (2.0 * H * m)
    return min(a_pitch, a_gap)


#: the longest guideway preview [control steps] (2 s at the default 200 Hz)
MAX_PREVIEW_STEPS = 400

#: track grid spacing [m] (the roughness is synthesised on it; docs/model.md)
TRACK_DX_M = 0.25
#: the largest track one pod may get: 2**24 samples (4,194 km at 0.25 m, 64 MB as float32; the roughness
#: synthesis needs ~16x that in scratch) and in all, so an impossible size is refused before allocation
MAX_TRACK_SAMPLES = 2**24
MAX_TRACK_BYTES = 2 * 2**30
#: control steps per episode (an evaluation records every step's signals: 10**7 steps x 8 signals x 8 B = 640 MB)
MAX_EPISODE_STEPS = 10**7

#: RK4 substeps per control step: each is four evaluations of the right-hand side, so 1000 substeps make one
#: control step of 1024 pods take seconds (the default is 4; the RK4 check asks for more only at a longer step)
MAX_SUBSTEPS = 1000
#: the longest sensor delay [control steps]: 2 s at the default 200 Hz (a delay line of 401 readings per pod)
MAX_SENSOR_DELAY_STEPS = 400
#: the largest sensor noise: as a scale on the default stds, or as one channel's std in SI units (the readings stay
#: far inside the float32 observations' +-1e9 bounds)
MAX_SENSOR_NOISE = 1e6
#: the largest survey error std [m] of the preview: a metre, 25x the air gap (the survey map is float32)
MAX_PREVIEW_NOISE_M = 1.0
#: the most pods of one vector env (the benchmark runs 1024; each pod has its own generator and rows)
MAX_NUM_ENVS = 2**16
#: the packed per-pod state rows of one env in all (the sensor delay line is most of a row), checked with the track
MAX_STATE_BYTES = 2 * 2**30

#: RK4's stability limit on the negative real axis is |λh| = 2.785; keep a margin
RK4_STIFFNESS_LIMIT = 2.7


#: the largest actuator force [N] accepted (ActuatorParams' force limits and damper force range): 200x the ideal
#: actuator's 50 kN. It moves a 50 kg primary by metres within one control step, which ends the episode, while every
#: reward term stays finite in float32; a force near the float range made the state, hence the observation, overflow
MAX_ACTUATOR_FORCE_N = 1e7


def check_actuators(actuators) -> None:
    """Refuse ActuatorParams forces above :data:`MAX_ACTUATOR_FORCE_N` (the argument is ``actuators``)."""
    for name in ("ideal_force_limit_N", "physical_force_limit_N", "damper_force_range_N"):
        v = getattr(actuators, name)
        if v > MAX_ACTUATOR_FORCE_N:
            raise ValueError(f"actuators: ActuatorParams.{name} = {v!r} is above the limit of "
                             f"{MAX_ACTUATOR_FORCE_N:g} N")


def check_rk4_step(dt, substeps, n_corners, vehicle, quarter, actuators, dr):
    """Refuse an integration step that cannot resolve the fastest mode (the damper).

    The stiffest term is the damper between the primary and the body: with damping
    ``c`` its mode decays at ``λ = c (1/m_p + 1/m_body)`` (the −1015 s⁻¹ pole of
    §2.3 at b_s). A semi-active damper in physical mode can reach ``c_max``; domain
    randomisation can make the masses lighter by the factor ``1 − dr``. The physical
    actuator's first-order lag (a state RK4 integrates) decays at ``2π bandwidth_hz``
    (188 s⁻¹ at 30 Hz, far inside the limit at the default step; the damper's lag is
    integrated exactly).
    """
    h = dt / substeps
    q = vehicle.corner_params if n_corners == 2 else quarter
    c = q.secondary_damping_N_s_per_m
    if actuators.mode == "physical":
        c = max(c, actuators.damper_max_N_s_per_m)
    if n_corners == 2:  # body mass seen at a corner: 1/m + (L/2)²/I
        inv_body = 1.0 / vehicle.body_mass_kg + (0.5 * vehicle.spacing_m) ** 2 / vehicle.pitch_inertia_kg_m2
    else:
        inv_body = 1.0 / q.secondary_mass_kg
    lam = c * (1.0 / q.primary_mass_kg + inv_body) / (1.0 - dr)
    if lam * h > RK4_STIFFNESS_LIMIT:
        need = lam * dt / RK4_STIFFNESS_LIMIT
        if need <= MAX_SUBSTEPS:
            advice = f"raise substeps to at least {math.ceil(need)}"
        else:  # more substeps than accepted: only a shorter control step helps
            advice = (f"shorten control_dt_s (it would need {need:.4g} substeps, above the limit of {MAX_SUBSTEPS:,})")
        raise ValueError(
            f"integration step control_dt_s/substeps = {h:.4g} s cannot resolve the damper mode "
            f"(c = {c:.4g} N s/m, {lam:.4g} 1/s with domain_randomization={dr}): λh = {lam * h:.3g} exceeds RK4's "
            f"limit {RK4_STIFFNESS_LIMIT}; {advice} or lower the actuators' ActuatorParams.damper_max_N_s_per_m"
        )
    if actuators.mode == "physical":
        lam_lag = 2.0 * math.pi * actuators.bandwidth_hz
        if lam_lag * h > RK4_STIFFNESS_LIMIT:
            raise ValueError(
                f"integration step control_dt_s/substeps = {h:.4g} s cannot resolve the actuator's lag (actuators: "
                f"ActuatorParams.bandwidth_hz = {actuators.bandwidth_hz!r} Hz, {lam_lag:.4g} 1/s): λh = "
                f"{lam_lag * h:.3g} exceeds RK4's limit {RK4_STIFFNESS_LIMIT}; shorten the step or lower "
                f"bandwidth_hz to at most {RK4_STIFFNESS_LIMIT / (2.0 * math.pi * h):.4g} Hz")


def check_scenario(scenario):
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")


#: the band of the white_noise_1mm track (``track.white_noise``'s default bandwidth_hz)
WHITE_NOISE_BANDWIDTH_HZ = 50.0


def check_scenario_speed(scenario: str, speed_m_s: float) -> None:
    """Refuse a scenario its track cannot be drawn for at the episode's initial speed.

    ``white_noise_1mm`` is flat up to 50 Hz at the pod's speed; on the 0.25 m track grid
    that band fits below the grid's Nyquist only from 2 x 50 Hz x 0.25 m = 25 m/s (the
    same test as ``track.white_noise``, made before any episode).
    """
    if scenario == "white_noise_1mm" and 2 * np.pi * WHITE_NOISE_BANDWIDTH_HZ / speed_m_s > np.pi / TRACK_DX_M:
        raise ValueError(
            f"scenario 'white_noise_1mm' needs an initial speed of at least "
            f"{2 * WHITE_NOISE_BANDWIDTH_HZ * TRACK_DX_M:g} m/s (its {WHITE_NOISE_BANDWIDTH_HZ:g} Hz band on the "
            f"{TRACK_DX_M} m track grid), got {speed_m_s:.4g} m/s (speed_m_s, or speed_profile at t = 0)")
