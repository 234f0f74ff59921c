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
            if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                      and v > 0):
                raise ValueError(f"{name} must be None or a positive finite number [m], got {v!r}")
        for name in ("acc_ref_m_s2", "travel_limit_m", "min_gap_m", "max_pitch_rad", "cost_travel_m",
                     "cost_gap_deviation_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        for name in ("effort_weight", "travel_weight", "gap_weight", "damper_weight", "termination_penalty"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.weighting not in ("none", "wk"):
            raise ValueError(f"reward_weighting must be 'none' or 'wk', got {self.weighting!r}")


def make_speed_profile(speed_m_s: float, speed_profile) -> Callable[[float], tuple[float, float]]:
    """Speed reference ``t -> (V_ref, dV_ref/dt)``.

    ``speed_profile`` is None (constant ``speed_m_s``), a pair ``(times_s, speeds_m_s)``
    (piecewise linear, held after the last point), or a callable ``t -> V``.
    """
    if speed_profile is None:
        v = float(speed_m_s)
        return None, v
    if callable(speed_profile):
        fn = speed_profile

        def value(t):
            try:
                v = float(fn(t))
            except (TypeError, ValueError) as e:
                raise ValueError(f"speed_profile({t:g}) must return a speed in m/s (a number): {e}") from None
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"speed_profile({t:g}) returned {v!r}: speeds must be positive and finite [m/s]")
            return v

        def prof(t, h=1e-4):
            return value(t), (value(t + h) - value(max(t - h, 0.0))) / (t + h - max(t - h, 0.0))

        return prof, value(0.0)
    try:
        times, speeds = (np.asarray(a, dtype=float) for a in speed_profile)
    except (TypeError, ValueError):
        raise ValueError("speed_profile must be None, a callable t -> V [m/s] or (times_s, speeds_m_s), "
                         f"got {speed_profile!r}") from None
    if not np.all(np.isfinite(times)):
        raise ValueError(f"speed_profile times must be finite, got {times}")
    if times.ndim != 1 or times.shape != speeds.shape or times.size < 2 or np.any(np.diff(times) <= 0):
        raise ValueError("speed_profile must be (times_s, speeds_m_s): 1-D, same length >= 2, increasing times")
    if np.any(speeds <= 0) or not np.all(np.isfinite(speeds)):
        raise ValueError(f"speed_profile speeds must be positive and finite, got {speeds}")
    slopes = np.diff(speeds) / np.diff(times)

    def prof(t):
        if t >= times[-1]:
            return float(speeds[-1]), 0.0
        i = max(int(np.searchsorted(times, t, side="right")) - 1, 0)
        return float(speeds[i] + slopes[i] * (t - times[i])), float(slopes[i])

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

#: RK4's stability limit on the negative real axis is |λh| = 2.785; keep a margin
RK4_STIFFNESS_LIMIT = 2.7


def check_rk4_step(dt, substeps, n_corners, vehicle, quarter, actuators, dr):
    """Refuse an integration step that cannot resolve the fastest mode (the damper).

    The stiffest term is the damper between the primary and the body: with damping
    ``c`` its mode decays at ``λ = c (1/m_p + 1/m_body)`` (the −1015 s⁻¹ pole of
    §2.3 at b_s). A semi-active damper in physical mode can reach ``c_max``; domain
    randomisation can make the masses lighter by the factor ``1 − dr``.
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
        raise ValueError(
            f"integration step control_dt_s/substeps = {h:.4g} s cannot resolve the damper mode "
            f"(c = {c:.4g} N s/m, {lam:.0f} 1/s with domain_randomization={dr}): λh = {lam * h:.2f} exceeds RK4's "
            f"limit {RK4_STIFFNESS_LIMIT}; raise substeps to at least {math.ceil(lam * dt / RK4_STIFFNESS_LIMIT)}"
            " or lower ActuatorParams.damper_max_N_s_per_m"
        )


def check_scenario(scenario):
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; choose one of {', '.join(SCENARIOS)}")
