"""The hardware points of the study: what one point is, its env arguments, and the quick and default grids."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

from hyperloop_env.model.params import ActuatorParams, QuarterParams, VehicleParams

__all__ = ["HardwarePoint", "NOMINAL", "quick_grid", "default_grid", "POINT_FIELDS"]

#: the columns that name a point in points.csv
POINT_FIELDS = ("force_limit_N", "bandwidth_hz", "damper_bandwidth_hz", "damper_force_range_N", "speed_m_s")


@dataclasses.dataclass(frozen=True)
class HardwarePoint:
    """One hardware point: the physical actuator and damper (:class:`ActuatorParams` fields) and the speed.

    The secondary spring and passive damper are Table 2's unless ``secondary_stiffness_N_per_m`` /
    ``secondary_damping_N_s_per_m`` say otherwise (the passive redesign).
    """

    force_limit_N: float = 5_000.0
    bandwidth_hz: float = 30.0
    damper_bandwidth_hz: float = 10.0
    damper_force_range_N: float = 20_000.0
    speed_m_s: float = 150.0
    secondary_stiffness_N_per_m: float | None = None
    secondary_damping_N_s_per_m: float | None = None

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"HardwarePoint.{f.name} must be a finite number > 0, got {v!r}")
        ActuatorParams(**self.actuator_fields())  # its own checks

    def actuator_fields(self) -> dict:
        return {"mode": "physical", "physical_force_limit_N": float(self.force_limit_N),
                "bandwidth_hz": float(self.bandwidth_hz), "damper_bandwidth_hz": float(self.damper_bandwidth_hz),
                "damper_force_range_N": float(self.damper_force_range_N)}

    @property
    def actuators(self) -> ActuatorParams:
        return ActuatorParams(**self.actuator_fields())

    @property
    def vehicle(self) -> VehicleParams | None:
        if self.secondary_stiffness_N_per_m is None and self.secondary_damping_N_s_per_m is None:
            return None
        q = QuarterParams()
        q = dataclasses.replace(
            q, secondary_stiffness_N_per_m=self.secondary_stiffness_N_per_m or q.secondary_stiffness_N_per_m,
            secondary_damping_N_s_per_m=self.secondary_damping_N_s_per_m or q.secondary_damping_N_s_per_m)
        return VehicleParams(corner=q)

    def env_kwargs(self, episode_s: float) -> dict:
        """The pod's env arguments at this point (everything else the env's defaults, as the benchmark's)."""
        kw = {"actuators": self.actuator_fields(), "speed_m_s": float(self.speed_m_s), "episode_s": float(episode_s)}
        if self.vehicle is not None:
            kw["vehicle"] = self.vehicle
        return kw

    def row(self) -> dict:
        return {k: float(getattr(self, k)) for k in POINT_FIELDS}

    @property
    def key(self) -> str:
        """A stable short name of the point (file names, resumption)."""
        d = json.dumps(dataclasses.asdict(self), sort_keys=True)
        tag = "_".join(f"{getattr(self, k):g}" for k in POINT_FIELDS)
        return f"{tag}_{hashlib.sha256(d.encode()).hexdigest()[:8]}"


NOMINAL = HardwarePoint()


def _dedupe(points):
    seen, out = set(), []
    for p in points:
        if p not in seen:
            seen.add(p)
            out.append(p)
    return out


def quick_grid() -> list[HardwarePoint]:
    """Coarse: the force limit at two bandwidths, at 150 m/s, the damper as it is (4 points)."""
    return _dedupe(HardwarePoint(force_limit_N=f, bandwidth_hz=b) for f in (5_000.0, 50_000.0) for b in (30.0, 200.0))


def default_grid() -> list[HardwarePoint]:
    """Force limit x actuator bandwidth at 150 m/s (the sizing plane, 5 x 3), then one factor at a time about the
    nominal point and about the largest actuator: the damper's bandwidth and range, and the speed."""
    pts = [HardwarePoint(force_limit_N=f, bandwidth_hz=b)
           for f in (2_500.0, 5_000.0, 10_000.0, 20_000.0, 50_000.0) for b in (10.0, 30.0, 200.0)]
    for base in (NOMINAL, HardwarePoint(force_limit_N=50_000.0, bandwidth_hz=200.0)):
        pts += [dataclasses.replace(base, damper_bandwidth_hz=db) for db in (30.0, 100.0)]
        pts += [dataclasses.replace(base, damper_force_range_N=r) for r in (10_000.0, 40_000.0)]
    pts += [dataclasses.replace(NOMINAL, speed_m_s=v) for v in (50.0, 100.0, 250.0)]
    return _dedupe(pts)
