"""The parameter row of the compiled kernels, and the levitation force laws in numpy.

The kernels of :mod:`hyperloop_env.model.physics` take the parameters of one pod as a flat
float row (one row per pod, so a batch may randomise per pod); the ``P_*`` indices
below are its layout, and :func:`quarter_param_vector` / :func:`pod_param_vector`
build it from the dataclasses of :mod:`hyperloop_env.model.params`. The kernels compile the
indices in as constants, so ``hyperloop_env.model.kernel_cache`` watches this file too.

Also here: the lift and drag laws (eq. 1a, 1b) and the magnetic stiffness (eq. 9) on
numpy arrays of any shape, for use outside the kernels (which have their own scalar
copies in :func:`hyperloop_env.model.physics._corner_s`). Pure Python: nothing here imports
numba, gymnasium or :mod:`hyperloop_env.model.physics`, which re-exports every name.
"""

from __future__ import annotations

import numpy as np

from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

# Parameter vector layout (one row per pod, so a batch may randomise per pod)
P_MP, P_MS, P_KS, P_BS, P_LL, P_LD, P_ALPHA, P_BETA = 0, 1, 2, 3, 4, 5, 6, 7
P_H0, P_W, P_KLIN, P_LINEAR, P_I, P_L, P_H = 8, 9, 10, 11, 12, 13, 14
P_FMAX, P_TAU, P_DRANGE, P_CMIN, P_CMAX, P_PHYS, P_KV, P_MTOT, P_V0 = 15, 16, 17, 18, 19, 20, 21, 22, 23
P_TAUD = 24  # semi-active damper lag [s] (0: none)
N_PARAMS = 25


# ---------------------------------------------------------------------------
# Eq. 1a / 1b / 9, numpy (any shape)


def lift_force(speed_m_s, gap_m, lev):
    """F_L = Λ_L V²/(V²+β²) e^(−α h)  [N] (eq. 1a)."""
    v2 = np.square(speed_m_s)
    return lev.lift_coefficient_N * v2 / (v2 + lev.transition_speed_m_s**2) * np.exp(-lev.decay_rate_per_m * np.asarray(gap_m))


def drag_force(speed_m_s, gap_m, lev):
    """F_D = Λ_D V/(V²+β²) e^(−α h)  [N] (eq. 1b)."""
    v = np.asarray(speed_m_s, dtype=float)
    return lev.drag_coefficient_N_m_per_s * v / (v * v + lev.transition_speed_m_s**2) * np.exp(-lev.decay_rate_per_m * np.asarray(gap_m))


def magnetic_stiffness(gap_m, lev, speed_m_s=None):
    """k_m* = Λ_L α e^(−α h0) (eq. 9); with ``speed_m_s`` the velocity factor of eq. 1a is kept."""
    k = lev.lift_coefficient_N * lev.decay_rate_per_m * np.exp(-lev.decay_rate_per_m * np.asarray(gap_m))
    if speed_m_s is not None:
        k = k * lev.velocity_factor(speed_m_s)
    return k


# ---------------------------------------------------------------------------
# Parameter vectors


def common_param_vector(q: QuarterParams, act: ActuatorParams, linear: bool) -> np.ndarray:
    act.check_passive_inside(q.secondary_damping_N_s_per_m)
    p = np.zeros(N_PARAMS)
    lev = q.levitation
    p[P_MP] = q.primary_mass_kg
    p[P_MS] = q.secondary_mass_kg
    p[P_KS] = q.secondary_stiffness_N_per_m
    p[P_BS] = q.secondary_damping_N_s_per_m
    p[P_LL] = lev.lift_coefficient_N
    p[P_LD] = lev.drag_coefficient_N_m_per_s
    p[P_ALPHA] = lev.decay_rate_per_m
    p[P_BETA] = lev.transition_speed_m_s
    p[P_H0] = q.equilibrium_gap_m
    p[P_W] = q.static_load_N
    p[P_KLIN] = q.magnetic_stiffness_N_per_m
    p[P_LINEAR] = 1.0 if linear else 0.0
    p[P_FMAX] = act.force_limit_N
    p[P_TAU] = act.time_constant_s
    p[P_DRANGE] = act.damper_force_range_N
    p[P_CMIN] = act.damper_min_N_s_per_m
    p[P_CMAX] = act.damper_max_N_s_per_m
    p[P_PHYS] = 1.0 if act.mode == "physical" else 0.0
    p[P_V0] = q.nominal_speed_m_s
    p[P_TAUD] = act.damper_time_constant_s
    return p


def quarter_param_vector(q: QuarterParams | None = None, act: ActuatorParams | None = None, linear: bool = False):
    """Flat parameter row of one quarter suspension for the compiled kernels."""
    q = q or QuarterParams()
    act = act or ActuatorParams()
    p = common_param_vector(q, act, linear)
    p[P_MTOT] = q.primary_mass_kg + q.secondary_mass_kg
    return p


def pod_param_vector(v: VehicleParams | None = None, act: ActuatorParams | None = None, linear: bool = False):
    """Flat parameter row of one 3-DOF pod for the compiled kernels (P_MS holds the body mass m)."""
    if linear:
        raise ValueError("pod_param_vector: the pod has no linear kernel; use pod_state_space for its linear model")
    v = v or VehicleParams()
    act = act or ActuatorParams()
    p = common_param_vector(v.corner_params, act, False)
    p[P_MS] = v.body_mass_kg
    p[P_I] = v.pitch_inertia_kg_m2
    p[P_L] = v.spacing_m
    p[P_H] = v.drag_lever_arm_m
    p[P_KV] = v.speed_gain_per_s
    p[P_MTOT] = v.total_mass_kg
    return p
