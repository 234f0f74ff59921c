"""The envs' constructor arguments, declared once: names, types, defaults and what they mean.

:class:`PodConfig` (``HyperloopPod-v1``) and :class:`QuarterConfig`
(``QuarterSuspension-v1``) share the fields of :class:`EnvConfig` and add their
physical parameters. The env constructors (single, vector, SB3) list the same
arguments in their signatures, so ``help()`` and an editor show them; a test
keeps those signatures equal to these fields. A config splits into what
:class:`~hyperloop_env.envs.core.SuspensionCore` takes (:meth:`EnvConfig.core_kwargs`)
and the reward and episode-end :class:`~hyperloop_env.envs.core.TaskConfig`
(:attr:`EnvConfig.task`).

The physical arguments (actuators, observe, scenario, the time steps, ...) are
checked where they are used, when the env builds its core; the reward weights
and limits here, in ``__post_init__``. Every number is checked for its type (a
bool is not a number), its range and, for sizes, a ceiling, before anything is
allocated: the ceilings are in :mod:`hyperloop_env.envs.limits` and listed in
the Arguments table of :class:`~hyperloop_env.envs.pod.PodEnv`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar, Literal

from hyperloop_env.envs.core import TaskConfig
from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

__all__ = ["EnvConfig", "PodConfig", "QuarterConfig", "Actuators", "Scenario", "SpeedProfile", "SensorNoise",
           "check_arguments"]

#: "physical" or "ideal" (ActuatorParams presets), an ActuatorParams, or a dict of its fields (from YAML)
Actuators = Literal["physical", "ideal"] | ActuatorParams | Mapping[str, Any]
#: the track of each episode (``core.SCENARIOS``)
Scenario = Literal["roughness", "bump_5mm", "step_1mm", "white_noise_1mm", "combined_sines"]
#: (times_s, speeds_m_s) piecewise linear (held after the last point), or a callable t [s] -> V [m/s]
SpeedProfile = tuple[Sequence[float], Sequence[float]] | Callable[[float], float]
#: a scale on the default noise standard deviations, or one standard deviation per observation
SensorNoise = float | Sequence[float]

# the EnvConfig fields that make up the TaskConfig, and the TaskConfig field each fills
_TASK_FIELDS = {
    "acc_ref_m_s2": "acc_ref_m_s2",
    "effort_weight": "effort_weight",
    "travel_weight": "travel_weight",
    "gap_weight": "gap_weight",
    "damper_weight": "damper_weight",
    "travel_limit_m": "travel_limit_m",
    "min_gap_m": "min_gap_m",
    "max_gap_m": "max_gap_m",
    "max_pitch_rad": "max_pitch_rad",
    "termination_penalty": "termination_penalty",
    "cost_travel_m": "cost_travel_m",
    "cost_gap_deviation_m": "cost_gap_deviation_m",
    "reward_weighting": "weighting",
}
# fields the env itself handles (not the core)
_ENV_FIELDS = ("render_mode",)


def check_arguments(unknown: Mapping[str, Any], accepted) -> None:
    """Raise a TypeError naming the ``unknown`` arguments and listing the ``accepted`` ones."""
    if unknown:
        raise TypeError(f"unknown argument(s) {sorted(unknown)}; accepted: {sorted(accepted)}")


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Arguments common to both envs (see the Arguments table of :class:`~hyperloop_env.envs.pod.PodEnv`)."""

    n_corners: ClassVar[int]
    """Number of corners of the model (2: the pod, 1: the quarter suspension)."""

    actuators: Actuators = "physical"
    """``"physical"`` (5 kN, 30 Hz lag, dissipative damper), ``"ideal"`` (50 kN, no lag), or ActuatorParams (a dict)."""
    observe: Literal["sensors", "state"] = "sensors"
    """``"sensors"`` (noisy, optionally delayed measurements) or ``"state"`` (the exact state)."""
    scenario: Scenario = "roughness"
    """Track of each episode: roughness, bump_5mm, step_1mm, white_noise_1mm or combined_sines."""
    speed_m_s: float = 150.0
    """Constant speed reference [m/s] (when speed_profile is None); > 0, the track within 2**24 samples."""
    speed_profile: SpeedProfile | None = None
    """(times_s, speeds_m_s) piecewise linear (≤ 100,000 points, > 0 over the episode), a callable t -> V, or None."""
    control_dt_s: float = 0.005
    """Control step [s]; > 0."""
    substeps: int = 4
    """RK4 integration substeps per control step: 1 to 1000 (enough to resolve the damper mode)."""
    episode_s: float = 5.0
    """Episode length [s]: the track is sized for it and the env truncates there; 1 to 10**7 control steps."""
    roughness_A_m: float = 1e-6
    """Roughness level A [m] of the track PSD (eq. 17: A/Ω²)."""
    roughness_form: Literal["eq17", "eq16"] = "eq17"
    """Roughness PSD form: ``"eq17"`` (A/Ω²) or ``"eq16"`` (the paper's literal form)."""
    domain_randomization: float = 0.0
    """±fraction on m_p, m_s and Λ_L, drawn at each reset (the paper: 0.2)."""
    sensor_noise: SensorNoise | None = 1.0
    """Scale on the default sensor-noise stds, or one std per observation (≤ 1e6); 0 or None: exact readings."""
    sensor_delay_steps: int = 0
    """Sensor delay [control steps]: 0 to 400 (2 s at the default 200 Hz)."""
    reward_weighting: Literal["none", "wk"] = "none"
    """Comfort term on the raw body acceleration (``"none"``) or its ISO 2631-1 Wk-weighted value (``"wk"``)."""
    acc_ref_m_s2: float = 1.0
    """Reference body acceleration a_ref [m/s²] of the comfort term; at least 1e-6."""
    effort_weight: float = 0.01
    """Weight w_u of the actuator-effort term; 0 to 1e6 (as every reward weight)."""
    travel_weight: float = 0.1
    """Weight w_x of the suspension-travel term."""
    gap_weight: float = 0.1
    """Weight w_h of the air-gap term."""
    damper_weight: float = 0.0
    """Weight w_d of the damper-command term (0: the damper is free, as in the paper)."""
    travel_limit_m: float = 0.04
    """Suspension travel |z_s − z_p| [m] that ends the episode; at least 1e-6."""
    min_gap_m: float = 0.005
    """Air gap [m] at or below which the episode ends (contact); > 0, below the equilibrium gap h0 (36 mm)."""
    max_gap_m: float | None = None
    """Air gap [m] at or above which the episode ends (lift-off), above h0; None: h0 + 2 ln(10)/α (80 mm)."""
    max_pitch_rad: float = 0.03490658503988659
    """|Pitch| [rad] at or above which the pod episode ends (2°); at most π/2."""
    termination_penalty: float = 50.0
    """Reward charged per control step left when an episode terminates early (c_T); 0 to 1e6."""
    cost_travel_m: float = 0.03
    """Soft limit on |suspension travel| [m]: each corner beyond it adds 1 to ``info["cost"]``."""
    cost_gap_deviation_m: float = 0.02
    """Soft limit on |h − h0| [m]: each corner beyond it adds 1 to ``info["cost"]``."""
    preview_s: float = 0.0
    """Guideway preview [s]: per corner, the surveyed track heights ahead each control step (0: none; ≤ 400 steps)."""
    preview_noise_m: float = 0.0
    """Survey error std [m] of the preview (a static error of the surveyed map, drawn per episode); at most 1 m."""
    render_mode: Literal["rgb_array"] | None = None
    """None or ``"rgb_array"`` (single envs only)."""

    def __post_init__(self):
        self.task  # noqa: B018 - builds the TaskConfig, which rejects impossible weights and limits

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """The argument names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_arguments(cls, arguments: Mapping[str, Any], unknown: Mapping[str, Any] | None = None,
                       also_accepted: Sequence[str] = ()):
        """The config of a constructor's ``arguments`` (its ``locals()``: names beyond the fields are ignored).

        ``unknown`` (the constructor's ``**unknown``) raises a TypeError naming them and listing the
        fields and ``also_accepted`` (the constructor's other parameters).
        """
        names = cls.field_names()
        check_arguments(unknown or {}, names + tuple(also_accepted))
        return cls(**{name: arguments[name] for name in names})

    @property
    def task(self) -> TaskConfig:
        """The reward weights and episode-end limits."""
        return TaskConfig(**{task_name: getattr(self, name) for name, task_name in _TASK_FIELDS.items()})

    def core_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :class:`~hyperloop_env.envs.core.SuspensionCore` (``task`` included)."""
        kw = {name: getattr(self, name) for name in self.field_names()
              if name not in _TASK_FIELDS and name not in _ENV_FIELDS}
        kw["task"] = self.task
        return kw


@dataclasses.dataclass(frozen=True)
class PodConfig(EnvConfig):
    """Arguments of ``HyperloopPod-v1``: the common ones and the vehicle."""

    n_corners: ClassVar[int] = 2

    vehicle: VehicleParams | None = None
    """Physical parameters of the pod (None: VehicleParams(), Table 2 and section 2.4)."""


@dataclasses.dataclass(frozen=True)
class QuarterConfig(EnvConfig):
    """Arguments of ``QuarterSuspension-v1``: the common ones, the corner and the linear model."""

    n_corners: ClassVar[int] = 1

    quarter: QuarterParams | None = None
    """Physical parameters of the corner (None: QuarterParams(), Table 2)."""
    linear: bool = False
    """The LTI model of eq. 10 (the magnetic spring k_m* of eq. 9) instead of the nonlinear lift."""
