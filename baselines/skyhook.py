"""Skyhook, groundhook and hybrid damping on the secondary damper.

Re-exported by :mod:`baselines.controllers` (see there for the registry and ``make_controller``).
"""

from __future__ import annotations

import control
import numpy as np

from . import design
from .base import DEFAULT_LEAK_RAD_S, EnvSpec, LinearController, check_method, check_positive, measurement_matrix

__all__ = ["SkyhookController", "DEFAULT_SKY_DAMPING_N_S_PER_M", "DEFAULT_GROUND_DAMPING_N_S_PER_M"]

#: c_sky: minimises the Wk-weighted body acceleration on ``roughness`` (see SkyhookController)
DEFAULT_SKY_DAMPING_N_S_PER_M = 3.0e4
#: c_ground: the passive b_s of Table 2
DEFAULT_GROUND_DAMPING_N_S_PER_M = 5.04e4


class SkyhookController(LinearController):
    """Skyhook, groundhook or hybrid damping on the secondary damper (the actuator stays off).

    Desired damper force on the primary (the body receives its opposite)::

        skyhook     F* = c_sky ż_s                      (body: −c_sky ż_s)
        groundhook  F* = −c_ground ż_p                  (primary: −c_ground ż_p)
        hybrid      F* = α c_sky ż_s − (1 − α) c_ground ż_p

    The command is the offset from the passive damper, ``u_d = F* − b_s (ż_s − ż_p)``,
    scaled by F_d and clipped to [-1, 1]. With ``actuators="physical"`` the env's
    damper realises the command projected on ``{c (ż_s − ż_p) : c_min ≤ c ≤ c_max}``:
    the classic semi-active (clipped) skyhook. With ``actuators="ideal"`` any force is
    realised: the ideal (active) skyhook.

    ``observe="state"``: ż_s and ż_p are observed. ``observe="sensors"``: the
    travel rate ``ż_s − ż_p`` is measured; ż_s is the complementary estimate
    :func:`baselines.design.body_velocity_estimator`,
    ``v̂_s = (a_s + ε s (z_s − z_t))/(s + ε)`` (body accelerometer integrated above
    ε = ``leak_rad_s`` = 1 rad/s, the rate of travel + gap below it; Tustin), and
    ż_p = v̂_s − travel rate.

    Pure groundhook (α = 0) takes the passive damping off the body
    (``u_d = −c_ground ż_p − b_s (ż_s − ż_p)``): with ideal actuators it leaves the
    body undamped and hits the travel limit on ``roughness``. It is offered for
    completeness and for the hybrid.

    Default c_sky = 3e4 N s/m (about 0.5 × the body's critical damping 2√(k_s m_s) =
    6.6e4): a search over 0 … 5e5 N s/m of the Wk-weighted body acceleration on
    ``roughness`` (QuarterSuspension-v0, observe="state", 16 seeds) found the best
    values at 4e4 (ideal: 1.35 m/s², passive 2.29) and 2e4–2.5e4 (physical: 1.72);
    3e4 is within 1 % of both. Larger c_sky is worse here: the command
    ``c_sky ż_s − b_s (ż_s − ż_p)`` then saturates at ±F_d (the passive force to cancel
    is already ~b_s × 0.3 m/s) and, in physical mode, the damper switches between
    c_min and c_max. c_ground defaults to b_s, α to 0.5.
    """

    name = "skyhook"
    OPTION_NAMES = ("mode", "sky_damping_N_s_per_m", "ground_damping_N_s_per_m", "hybrid_alpha", "leak_rad_s",
                    "discretisation")

    def __init__(self, spec: EnvSpec, mode="skyhook", sky_damping_N_s_per_m=DEFAULT_SKY_DAMPING_N_S_PER_M,
                 ground_damping_N_s_per_m=DEFAULT_GROUND_DAMPING_N_S_PER_M, hybrid_alpha=0.5,
                 leak_rad_s=DEFAULT_LEAK_RAD_S, discretisation="tustin"):
        cls = type(self).__name__
        if mode not in ("skyhook", "groundhook", "hybrid"):
            raise ValueError(f"{cls}: mode must be 'skyhook', 'groundhook' or 'hybrid', got {mode!r}")
        c_sky = check_positive(cls, "sky_damping_N_s_per_m", sky_damping_N_s_per_m, allow_zero=True)
        c_gnd = check_positive(cls, "ground_damping_N_s_per_m", ground_damping_N_s_per_m, allow_zero=True)
        alpha = check_positive(cls, "hybrid_alpha", hybrid_alpha, allow_zero=True)
        if alpha > 1:
            raise ValueError(f"{cls}: hybrid_alpha must be in [0, 1], got {hybrid_alpha!r}")
        leak = check_positive(cls, "leak_rad_s", leak_rad_s)
        check_method(cls, "discretisation", discretisation)
        a = {"skyhook": 1.0, "groundhook": 0.0, "hybrid": alpha}[mode]
        self.options = dict(mode=mode, sky_damping_N_s_per_m=c_sky, ground_damping_N_s_per_m=c_gnd,
                            hybrid_alpha=alpha, leak_rad_s=leak, discretisation=discretisation)
        b_s = spec.corner.secondary_damping_N_s_per_m
        k_vs = a * c_sky  # gain on ż_s of F*
        k_vp = -(1.0 - a) * c_gnd  # gain on ż_p of F*
        dt = spec.control_dt_s
        if spec.observe == "state":
            block = design.STATE_BLOCK
            rows = [[(1.0, "zdot_s")], [(1.0, "zdot_p")]]
            # u_d = k_vs ż_s + k_vp ż_p − b_s (ż_s − ż_p); no state
            D = np.array([[0.0, 0.0], [k_vs - b_s, k_vp + b_s]])
            sysd = control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), D, dt)
            names = ("zdot_s", "zdot_p")
        else:
            block = design.SENSOR_BLOCK
            rows = [[(1.0, "body_acceleration")], [(1.0, "suspension_travel")], [(1.0, "air_gap_deviation")],
                    [(1.0, "suspension_travel_rate")]]
            # v̂_s from [a_s, travel, gap]; ż_p = v̂_s − r; u_d = (k_vs + k_vp) v̂_s − (k_vp + b_s) r
            est = design.discretise(design.body_velocity_estimator(leak), dt, discretisation)
            Ai, Bi, Ci, Di = (np.asarray(m) for m in (est.A, est.B, est.C, est.D))
            g = k_vs + k_vp
            B = np.hstack([Bi, np.zeros((Ai.shape[0], 1))])
            C = np.vstack([np.zeros_like(Ci), g * Ci])
            D = np.vstack([np.zeros(4), np.append(g * Di[0], -(k_vp + b_s))])
            sysd = control.ss(Ai, B, C, D, dt)
            names = ("body_acceleration", "suspension_travel", "air_gap_deviation", "suspension_travel_rate")
        super().__init__(spec, measurement_matrix(block, rows), sysd, names)
