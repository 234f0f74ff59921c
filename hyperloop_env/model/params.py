"""Physical parameters of the pod, as frozen dataclasses with SI units.

Sources are the paper's tables (Table 1: Inductrack levitation, Table 2: quarter
suspension, section 2.4: 3-DOF vehicle) and ``docs/reference.md`` section 3 for
the gaps the paper leaves (static balance, geometry L and H).

Derived quantities (equilibrium gap, static load, magnetic stiffness, the default
suspension spacing) are properties computed from the fields, never stored defaults.
Variants come from :func:`dataclasses.replace`; ``__post_init__`` rejects impossible
values with a :class:`ValueError` naming the field and the value.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

__all__ = [
    "LevitationParams",
    "QuarterParams",
    "VehicleParams",
    "ActuatorParams",
    "BALANCE_MODES",
]

#: How the static weight is carried; see :class:`QuarterParams`.
BALANCE_MODES = ("table2", "weight")


def _check_positive(obj, names, allow_zero=()):
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{type(obj).__name__}.{name} must be a real number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{type(obj).__name__}.{name} must be finite, got {value!r}")
        if name in allow_zero:
            if value < 0:
                raise ValueError(f"{type(obj).__name__}.{name} must be >= 0, got {value!r}")
        elif value <= 0:
            raise ValueError(f"{type(obj).__name__}.{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class LevitationParams:
    """Inductrack (Halbach array) lift and drag law, paper eq. 1a/1b and Table 1.

    ``F_L = Λ_L V²/(V²+β²) e^(−α h)``, ``F_D = Λ_D V/(V²+β²) e^(−α h)``.
    Table 1's ``Λ_D = Λ_L β`` to 5 digits, so ``F_D = F_L β / V``.
    """

    lift_coefficient_N: float = 3.0712e5
    """Λ_L [N] (Table 1 writes T² m³/H, which is N)."""
    drag_coefficient_N_m_per_s: float = 16.5620e5
    """Λ_D [N m/s]."""
    decay_rate_per_m: float = 104.7199
    """α [1/m] = 4π/λ; λ ≈ 0.12 m Halbach wavelength."""
    transition_speed_m_s: float = 5.3927
    """β [m/s]: the speed at which lift is half its high-speed value."""

    def __post_init__(self):
        _check_positive(self, [f.name for f in dataclasses.fields(self)])

    @property
    def halbach_wavelength_m(self) -> float:
        return 4.0 * math.pi / self.decay_rate_per_m

    def velocity_factor(self, speed_m_s: float) -> float:
        """``V²/(V²+β²)`` of eq. 1a."""
        v2 = speed_m_s * speed_m_s
        return v2 / (v2 + self.transition_speed_m_s**2)


@dataclass(frozen=True)
class QuarterParams:
    """2-DOF quarter suspension, paper eq. 10 and Table 2.

    Static balance (docs/reference.md §3.1). Tables 1 and 2 are not in static balance:
    with an exponential lift the stiffness at static balance is always α·W. Two
    documented resolutions are offered through ``balance``:

    ``"table2"`` (default, reproduces the paper)
        The nonlinear lift is written as a perturbation about the gap ``h0`` at
        which the lift law's stiffness at the nominal speed equals Table 2's
        ``k_m*``: ``h0 = ln(Λ_L α f(V0)/k_m*)/α`` (36.00 mm; f(V0) = V0²/(V0²+β²)
        is kept so the linearisation is exact, not just close). The weight the
        magnets carry in that state, ``W_q = k_m*/α`` (7.07 kN), is balanced
        separately (think of it as the part of gravity the lift carries at rest;
        the rest is outside this model). The vertical magnetic force is
        ``F_L(V, h) − W_q``, zero at equilibrium.
    ``"weight"``
        Gravity ``(m_p + m_s) g`` is carried by the lift alone. The equilibrium gap
        solves ``F_L(V0, h0) = (m_p + m_s) g`` (29.8 mm) and the magnetic
        stiffness is ``α (m_p + m_s) g`` (1.41e6 N/m), not Table 2's.
    """

    primary_mass_kg: float = 50.0
    """m_p: magnet package and bogie per corner (Table 2)."""
    secondary_mass_kg: float = 1325.0
    """m_s: body mass carried by one corner (Table 2)."""
    secondary_stiffness_N_per_m: float = 8.125e5
    """k_s (Table 2)."""
    secondary_damping_N_s_per_m: float = 5.040e4
    """b_s (Table 2); the passive damper, and the semi-active damper at zero command."""
    table2_magnetic_stiffness_N_per_m: float = 7.405e5
    """k_m* as printed in Table 2; used by ``balance="table2"``."""
    levitation: LevitationParams = field(default_factory=LevitationParams)
    nominal_speed_m_s: float = 150.0
    """V0: the speed of the operating point (paper section 4)."""
    gravity_m_s2: float = 9.81
    balance: str = "table2"
    """``"table2"`` or ``"weight"``; see the class docstring."""

    def __post_init__(self):
        _check_positive(
            self,
            [
                "primary_mass_kg",
                "secondary_mass_kg",
                "secondary_stiffness_N_per_m",
                "secondary_damping_N_s_per_m",
                "table2_magnetic_stiffness_N_per_m",
                "nominal_speed_m_s",
                "gravity_m_s2",
            ],
        )
        if not isinstance(self.levitation, LevitationParams):
            raise ValueError(f"QuarterParams.levitation must be LevitationParams, got {self.levitation!r}")
        if self.balance not in BALANCE_MODES:
            raise ValueError(f"QuarterParams.balance must be one of {BALANCE_MODES}, got {self.balance!r}")
        if self.equilibrium_gap_m <= 0:
            raise ValueError(
                f"QuarterParams: the equilibrium gap is {self.equilibrium_gap_m:.4g} m (<= 0): "
                "the magnets cannot carry this load at this speed"
            )

    @property
    def static_load_N(self) -> float:
        """W_q: the vertical load the magnets carry at equilibrium."""
        if self.balance == "table2":
            return self.table2_magnetic_stiffness_N_per_m / self.levitation.decay_rate_per_m
        return (self.primary_mass_kg + self.secondary_mass_kg) * self.gravity_m_s2

    @property
    def equilibrium_gap_m(self) -> float:
        """h0: the air gap where ``F_L(V0, h0) = W_q``."""
        lev = self.levitation
        lift0 = lev.lift_coefficient_N * lev.velocity_factor(self.nominal_speed_m_s)
        return math.log(lift0 / self.static_load_N) / lev.decay_rate_per_m

    @property
    def magnetic_stiffness_N_per_m(self) -> float:
        """k_m: −∂F_L/∂h at (V0, h0) = α W_q (eq. 9). Equals Table 2's k_m* for ``"table2"``."""
        return self.levitation.decay_rate_per_m * self.static_load_N

    def scaled(self, primary_mass=1.0, secondary_mass=1.0, lift_coefficient=1.0) -> "QuarterParams":
        """A copy with m_p, m_s and Λ_L multiplied by the given factors (uncertainty study, §2.3).

        Under ``"table2"`` the operating gap h0 is kept, so scaling Λ_L scales the
        magnetic stiffness and the static load it carries (as the paper's ±20 % on Λ_L).
        """
        lev = dataclasses.replace(
            self.levitation, lift_coefficient_N=self.levitation.lift_coefficient_N * lift_coefficient
        )
        return dataclasses.replace(
            self,
            primary_mass_kg=self.primary_mass_kg * primary_mass,
            secondary_mass_kg=self.secondary_mass_kg * secondary_mass,
            table2_magnetic_stiffness_N_per_m=self.table2_magnetic_stiffness_N_per_m * lift_coefficient,
            levitation=lev,
        )


@dataclass(frozen=True)
class VehicleParams:
    """Planar 3-DOF pod (surge, heave, pitch), paper section 2.4 and eq. 13.

    Geometry (docs/reference.md §3.3): L and H are not printed. With point supports at
    ±L/2 the body's mass matrix in the corner coordinates decouples exactly when
    ``m/4 = I_θ/L²``, i.e. ``L = 2√(I_θ/m)`` = 0.637 m; each corner then carries
    m/2 = 1325 kg, which is Table 2's m_s: the pod really is two quarter
    suspensions, as the paper says. That is the default (``suspension_spacing_m=None``).
    H is the height of the levitation plane below the centre of mass; the drag of
    each corner and the propulsion (a linear motor in the same plane) act there.
    """

    body_mass_kg: float = 2650.0
    """m: the body (both corners' secondary mass)."""
    pitch_inertia_kg_m2: float = 268.8
    """I_θ about the lateral axis through the centre of mass."""
    suspension_spacing_m: float | None = None
    """L: front-to-rear distance of the two corners; None selects 2√(I_θ/m)."""
    drag_lever_arm_m: float = 0.3
    """H: levitation plane below the centre of mass (our choice; the paper gives none)."""
    corner: QuarterParams = field(default_factory=QuarterParams)
    """Primary suspension, magnets and secondary spring/damper of each corner (Table 2)."""
    speed_gain_per_s: float = 2.0
    """k_v: bandwidth of the propulsion's speed loop ``P = F_D,ff + m_tot (dV_ref/dt + k_v (V_ref − V))``."""

    def __post_init__(self):
        _check_positive(self, ["body_mass_kg", "pitch_inertia_kg_m2", "speed_gain_per_s"])
        _check_positive(self, ["drag_lever_arm_m"], allow_zero=("drag_lever_arm_m",))
        if self.suspension_spacing_m is not None:
            _check_positive(self, ["suspension_spacing_m"])
        if not isinstance(self.corner, QuarterParams):
            raise ValueError(f"VehicleParams.corner must be QuarterParams, got {self.corner!r}")

    @property
    def spacing_m(self) -> float:
        """L actually used."""
        if self.suspension_spacing_m is not None:
            return float(self.suspension_spacing_m)
        return 2.0 * math.sqrt(self.pitch_inertia_kg_m2 / self.body_mass_kg)

    @property
    def total_mass_kg(self) -> float:
        """Surge mass: body plus both primaries."""
        return self.body_mass_kg + 2.0 * self.corner.primary_mass_kg

    @property
    def corner_params(self) -> QuarterParams:
        """The corner as a quarter suspension carrying m/2 of the body."""
        return dataclasses.replace(self.corner, secondary_mass_kg=self.body_mass_kg / 2.0)


@dataclass(frozen=True)
class ActuatorParams:
    """Primary actuator and semi-active secondary damper (docs/reference.md §3.6).

    ``mode="ideal"`` reproduces the paper: the primary force is applied as
    commanded (within ``ideal_force_limit_N``, wide enough never to bind in the
    paper's scenarios) and the secondary damper adds any commanded force to the
    passive ``b_s`` force, even one that injects energy.

    ``mode="physical"``: the primary actuator (electro-hydraulic, between the magnet
    package and the body) has a force limit and a first-order lag; the secondary
    damper can only dissipate: its force on the primary is ``c·(ż_s − ż_p)`` with
    ``c_min ≤ c ≤ c_max``. A commanded force outside that set is projected onto it.

    Force placement (docs/reference.md §3.4): the primary actuator pushes the primary mass
    with +F and the body corner with −F (it sits in parallel with the secondary
    spring); the damper likewise acts between primary and body. This is where eq. 18
    puts the lead compensator's force (on m_p, in the inner loop).
    """

    mode: str = "physical"
    ideal_force_limit_N: float = 50_000.0
    """Primary actuator range in ideal mode (about 4x the corner weight)."""
    physical_force_limit_N: float = 5_000.0
    """Primary actuator saturation in physical mode (about 0.4x the corner weight)."""
    bandwidth_hz: float = 30.0
    """First-order bandwidth of the physical primary actuator (typical electro-hydraulic)."""
    damper_bandwidth_hz: float = 10.0
    """First-order bandwidth of the physical semi-active damper's response to its command.

    Magnetorheological and valve-controlled dampers take tens of milliseconds to change
    force: an experimental study of an MR damper built for vehicle suspensions measured a
    time constant (63.2 % of the step) of 15.4 ms switching on and 13.9 ms switching off
    (ASME IDETC/CIE 2003, response time of MR dampers for automotive suspensions). 10 Hz
    is a 15.9 ms time constant. The realised damper command (the force offset asked of the
    damper, before its projection onto the dissipative band) follows the commanded one
    through this lag; see docs/model.md, *Actuators*.
    """
    damper_force_range_N: float = 20_000.0
    """Range of the damper command: action ±1 asks for b_s·v ± this force."""
    damper_min_N_s_per_m: float = 5_000.0
    """c_min of the physical semi-active damper (about 0.1 b_s)."""
    damper_max_N_s_per_m: float = 80_000.0
    """c_max of the physical semi-active damper (about 1.6 b_s).

    Not higher, because the damper between the 50 kg primary and the body is the
    stiffest term of the model: at ``c`` its mode decays at ``λ = c (1/m_p + 1/m_body)``
    (1660 s⁻¹ at 8e4). The default RK4 step (5 ms / 4 substeps) resolves it up to
    ``λh ≈ 2.6`` (m_p −20 % with domain randomisation included); an earlier 2e5 put
    the body acceleration under a saturated damper 38 % off the converged solution.
    The env refuses a combination beyond RK4's stability limit (``SuspensionCore``),
    and ``tests/envs/test_envs.py`` checks 4 substeps against 32 under a stiff damper.
    """

    def __post_init__(self):
        if self.mode not in ("ideal", "physical"):
            raise ValueError(f"ActuatorParams.mode must be 'ideal' or 'physical', got {self.mode!r}")
        _check_positive(
            self,
            [
                "ideal_force_limit_N",
                "physical_force_limit_N",
                "bandwidth_hz",
                "damper_bandwidth_hz",
                "damper_force_range_N",
                "damper_min_N_s_per_m",
                "damper_max_N_s_per_m",
            ],
        )
        if self.damper_min_N_s_per_m > self.damper_max_N_s_per_m:
            raise ValueError(
                f"ActuatorParams.damper_min_N_s_per_m ({self.damper_min_N_s_per_m}) exceeds "
                f"damper_max_N_s_per_m ({self.damper_max_N_s_per_m})"
            )

    @property
    def force_limit_N(self) -> float:
        return self.ideal_force_limit_N if self.mode == "ideal" else self.physical_force_limit_N

    @property
    def time_constant_s(self) -> float:
        """Primary actuator lag; 0 in ideal mode."""
        return 0.0 if self.mode == "ideal" else 1.0 / (2.0 * math.pi * self.bandwidth_hz)

    @property
    def damper_time_constant_s(self) -> float:
        """Semi-active damper lag; 0 in ideal mode (the paper's damper responds at once)."""
        return 0.0 if self.mode == "ideal" else 1.0 / (2.0 * math.pi * self.damper_bandwidth_hz)

    def check_passive_inside(self, b_s: float) -> None:
        """The zero action must be exactly the passive damper: b_s ∈ [c_min, c_max]."""
        if self.mode == "physical" and not (self.damper_min_N_s_per_m <= b_s <= self.damper_max_N_s_per_m):
            raise ValueError(
                f"ActuatorParams: b_s = {b_s} must lie in [damper_min_N_s_per_m, damper_max_N_s_per_m] = "
                f"[{self.damper_min_N_s_per_m}, {self.damper_max_N_s_per_m}] so that the zero action is passive"
            )
