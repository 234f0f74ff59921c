"""Parameter dataclasses: Table 1/2 values, derived quantities, validation (params.py)."""

import dataclasses
import math

import numpy as np
import pytest

from hyperloop_env.model import physics
from hyperloop_env.model.params import ActuatorParams, LevitationParams, QuarterParams, VehicleParams


# ---------------------------------------------------------------------------
# Derived quantities (docs/reference.md §2, §3.1, §3.3)


def test_table2_balance_reproduces_k_m_star():
    q = QuarterParams()
    assert q.balance == "table2"
    assert q.magnetic_stiffness_N_per_m == pytest.approx(7.405e5, rel=1e-12)
    # h0 where the lift law's stiffness equals k_m* (36.0 mm), and the lift there (7.07 kN)
    assert q.equilibrium_gap_m == pytest.approx(0.0360, abs=5e-5)
    assert q.static_load_N == pytest.approx(7.07e3, rel=1e-3)
    lift = physics.lift_force(q.nominal_speed_m_s, q.equilibrium_gap_m, q.levitation)
    assert lift == pytest.approx(q.static_load_N, rel=1e-12)
    k = physics.magnetic_stiffness(q.equilibrium_gap_m, q.levitation, speed_m_s=q.nominal_speed_m_s)
    assert k == pytest.approx(7.405e5, rel=1e-12)


def test_weight_balance_has_its_own_stiffness():
    q = QuarterParams(balance="weight")
    weight = (q.primary_mass_kg + q.secondary_mass_kg) * q.gravity_m_s2
    assert q.static_load_N == pytest.approx(weight)
    assert q.equilibrium_gap_m == pytest.approx(0.0298, abs=5e-5)
    # with an exponential lift the stiffness at static balance is alpha * W, whatever Lambda_L is
    assert q.magnetic_stiffness_N_per_m == pytest.approx(q.levitation.decay_rate_per_m * weight)
    assert q.magnetic_stiffness_N_per_m == pytest.approx(1.41e6, rel=2e-3)
    assert physics.lift_force(q.nominal_speed_m_s, q.equilibrium_gap_m, q.levitation) == pytest.approx(weight)


def test_levitation_table1_relations():
    lev = LevitationParams()
    # Lambda_D = Lambda_L * beta to 5 digits, so F_D = F_L beta / V
    assert lev.drag_coefficient_N_m_per_s == pytest.approx(lev.lift_coefficient_N * lev.transition_speed_m_s, rel=1e-4)
    assert lev.halbach_wavelength_m == pytest.approx(0.12, rel=1e-5)
    assert lev.velocity_factor(150.0) == pytest.approx(0.9987, abs=1e-4)
    assert lev.velocity_factor(lev.transition_speed_m_s) == pytest.approx(0.5)
    lift = physics.lift_force(150.0, 0.03, lev)
    drag = physics.drag_force(150.0, 0.03, lev)
    assert lift / drag == pytest.approx(150.0 / lev.transition_speed_m_s, rel=1e-4)  # ~27.8


def test_default_spacing_decouples_the_body():
    v = VehicleParams()
    assert v.spacing_m == pytest.approx(2.0 * math.sqrt(v.pitch_inertia_kg_m2 / v.body_mass_kg))
    assert v.spacing_m == pytest.approx(0.637, abs=5e-4)
    # m/4 = I/L^2: the corner mass matrix of the body is diagonal, each corner carries m/2 = Table 2's m_s
    m, inertia, half = v.body_mass_kg, v.pitch_inertia_kg_m2, v.spacing_m / 2
    # z_c = (z_f + z_r)/2, theta = (z_f - z_r)/L  ->  M_corner = T^T diag(m, I) T
    T = np.array([[0.5, 0.5], [1 / (2 * half), -1 / (2 * half)]])
    M_corner = T.T @ np.diag([m, inertia]) @ T
    assert M_corner[0, 1] == pytest.approx(0.0, abs=1e-9 * m)
    assert M_corner[0, 0] == pytest.approx(m / 2)
    assert v.corner_params.secondary_mass_kg == pytest.approx(QuarterParams().secondary_mass_kg)
    assert v.total_mass_kg == pytest.approx(2650.0 + 2 * 50.0)
    assert v.drag_lever_arm_m == 0.3
    assert VehicleParams(suspension_spacing_m=1.5).spacing_m == 1.5


def test_scaled_keeps_the_operating_gap():
    q = QuarterParams()
    s = q.scaled(primary_mass=1.2, secondary_mass=0.8, lift_coefficient=1.2)
    assert s.primary_mass_kg == pytest.approx(60.0)
    assert s.secondary_mass_kg == pytest.approx(1060.0)
    assert s.levitation.lift_coefficient_N == pytest.approx(1.2 * q.levitation.lift_coefficient_N)
    assert s.equilibrium_gap_m == pytest.approx(q.equilibrium_gap_m, rel=1e-12)
    assert s.magnetic_stiffness_N_per_m == pytest.approx(1.2 * q.magnetic_stiffness_N_per_m)
    assert q.primary_mass_kg == 50.0  # the original is untouched (frozen)


def test_replace_variants_and_frozen():
    q = QuarterParams()
    q2 = dataclasses.replace(q, secondary_damping_N_s_per_m=2e4)
    assert q2.secondary_damping_N_s_per_m == 2e4 and q.secondary_damping_N_s_per_m == 5.04e4
    v2 = dataclasses.replace(VehicleParams(), corner=q2, drag_lever_arm_m=0.0)
    assert v2.corner_params.secondary_damping_N_s_per_m == 2e4
    a2 = dataclasses.replace(ActuatorParams(), mode="ideal")
    assert a2.time_constant_s == 0.0 and a2.force_limit_N == a2.ideal_force_limit_N
    assert ActuatorParams().time_constant_s == pytest.approx(1 / (2 * math.pi * 30.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        q.primary_mass_kg = 1.0  # type: ignore[misc]


# ---------------------------------------------------------------------------
# Validation: ValueError naming the field and the value


@pytest.mark.parametrize(
    "cls, field, value",
    [
        (QuarterParams, "primary_mass_kg", -1.0),
        (QuarterParams, "primary_mass_kg", 0.0),
        (QuarterParams, "secondary_mass_kg", float("nan")),
        (QuarterParams, "secondary_stiffness_N_per_m", 0.0),
        (QuarterParams, "secondary_stiffness_N_per_m", -8.125e5),
        (QuarterParams, "secondary_damping_N_s_per_m", float("inf")),
        (QuarterParams, "table2_magnetic_stiffness_N_per_m", -1.0),
        (QuarterParams, "nominal_speed_m_s", 0.0),
        (LevitationParams, "lift_coefficient_N", 0.0),
        (LevitationParams, "decay_rate_per_m", float("nan")),
        (VehicleParams, "body_mass_kg", -2650.0),
        (VehicleParams, "pitch_inertia_kg_m2", 0.0),
        (VehicleParams, "suspension_spacing_m", -0.5),
        (VehicleParams, "drag_lever_arm_m", -0.1),
        (ActuatorParams, "bandwidth_hz", 0.0),
        (ActuatorParams, "damper_max_N_s_per_m", float("nan")),
    ],
)
def test_invalid_values_name_field_and_value(cls, field, value):
    with pytest.raises(ValueError) as err:
        cls(**{field: value})
    msg = str(err.value)
    assert field in msg
    assert repr(value) in msg or str(value) in msg


def test_non_numbers_rejected():
    with pytest.raises(ValueError, match="primary_mass_kg"):
        QuarterParams(primary_mass_kg="50")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="primary_mass_kg"):
        QuarterParams(primary_mass_kg=True)  # type: ignore[arg-type]


def test_bad_balance_and_mode_strings():
    with pytest.raises(ValueError, match=r"balance.*'static'"):
        QuarterParams(balance="static")
    with pytest.raises(ValueError, match=r"mode.*'linear'"):
        ActuatorParams(mode="linear")


def test_zero_drag_lever_is_allowed():
    assert VehicleParams(drag_lever_arm_m=0.0).drag_lever_arm_m == 0.0


def test_impossible_load_rejected():
    # a lift coefficient too small to carry the corner weight at any positive gap
    weak = LevitationParams(lift_coefficient_N=1e3)
    with pytest.raises(ValueError, match="equilibrium gap"):
        QuarterParams(levitation=weak, balance="weight")


def test_damper_range_checks():
    with pytest.raises(ValueError, match="damper_min_N_s_per_m"):
        ActuatorParams(damper_min_N_s_per_m=3e5, damper_max_N_s_per_m=2e5)
    # the zero action must be the passive damper: b_s has to lie inside [c_min, c_max]
    act = ActuatorParams(damper_min_N_s_per_m=6e4)
    with pytest.raises(ValueError, match="b_s"):
        physics.quarter_param_vector(QuarterParams(), act)
    ActuatorParams(mode="ideal", damper_min_N_s_per_m=6e4).check_passive_inside(5.04e4)  # ideal: no constraint
    ActuatorParams().check_passive_inside(QuarterParams().secondary_damping_N_s_per_m)
