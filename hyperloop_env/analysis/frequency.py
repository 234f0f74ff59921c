"""The frequency analysis of a set of policies: stepped sine for all, python-control for the linear ones, margins.

:func:`analyse_frequency` returns a :class:`FrequencyAnalysis` (data only; the figures are drawn by
:mod:`hyperloop_env.analysis.figures`, the files written by :mod:`hyperloop_env.analysis.report`).
Rows, one per (controller, source, excitation, output, frequency), are what ``transmissibility.csv``
holds: ``gain`` [output unit per metre of guideway elevation, SI], ``phase_deg``, ``thd`` (stepped
sine only) and ``amplitude_m`` (the sine's amplitude; empty for the linear model).
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np

from hyperloop_env.analysis.linear import (
    EXCITATIONS,
    LINEAR_OUTPUTS,
    MARGIN_CHANNELS,
    linear_response,
    loop_margins,
    pod_loop,
)
from hyperloop_env.analysis.policies import AnalysedPolicy, linear_realisation
from hyperloop_env.analysis.sweep import SweepPlan, SweepResult, run_sweep
from hyperloop_env.envs import tasks

__all__ = ["OUTPUT_UNITS", "FrequencyAnalysis", "ControllerResponse", "analyse_frequency", "CSV_COLUMNS",
           "MARGIN_COLUMNS"]

#: the unit of each output's gain (per metre of guideway elevation)
OUTPUT_UNITS = {
    "body_acc_heave": "m/s^2 per m", "body_acc_pitch": "rad/s^2 per m", "body_acc_front": "m/s^2 per m",
    "body_acc_rear": "m/s^2 per m", "travel_front": "m per m", "travel_rear": "m per m", "air_gap_front": "m per m",
    "air_gap_rear": "m per m", "actuator_force_front": "N per m", "actuator_force_rear": "N per m",
}
CSV_COLUMNS = ("controller", "source", "excitation", "output", "unit", "frequency_hz", "gain", "phase_deg", "thd",
               "amplitude_m")
MARGIN_COLUMNS = ("controller", "channel", "exact", "stable", "gain_margin_up_db", "gain_margin_down_db",
                  "disk_margin", "disk_gain_margin_db", "disk_phase_margin_deg", "classical_gain_margin_db",
                  "classical_phase_margin_deg", "gain_crossover_hz", "phase_crossover_hz")


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerResponse:
    """One controller's stepped sine, and (linear controllers) its linear model's responses and margins."""

    name: str
    source: str
    sweep: SweepResult
    linear: dict | None
    """``{excitation: (n_freq, n_outputs) complex}`` on the sweep's frequencies, or None"""
    linear_exact: bool
    """the realisation is the whole controller (False: its linear part, e.g. lqg with the physical damper)"""
    margins: list
    """one dict per broken command (:func:`~hyperloop_env.analysis.linear.loop_margins`), [] if not linear"""

    def rows(self) -> list[dict]:
        out = []
        f = self.sweep.frequencies_hz
        for j, o in enumerate(self.sweep.outputs):
            for i in range(f.size):
                h = self.sweep.response[i, j]
                out.append({"controller": self.name, "source": "stepped_sine", "excitation": "track", "output": o,
                            "unit": OUTPUT_UNITS[o], "frequency_hz": f[i], "gain": abs(h),
                            "phase_deg": math.degrees(np.angle(h)) if np.isfinite(h) else math.nan,
                            "thd": self.sweep.thd[i, j], "amplitude_m": self.sweep.amplitude_m})
        for exc, H in (self.linear or {}).items():
            for j, o in enumerate(LINEAR_OUTPUTS):
                for i in range(f.size):
                    h = H[i, j]
                    out.append({"controller": self.name, "source": "linear", "excitation": exc, "output": o,
                                "unit": OUTPUT_UNITS[o], "frequency_hz": f[i], "gain": abs(h),
                                "phase_deg": math.degrees(np.angle(h)), "thd": math.nan, "amplitude_m": math.nan})
        return out

    def margin_rows(self) -> list[dict]:
        return [{"controller": self.name, "exact": self.linear_exact, **m} for m in self.margins]


@dataclasses.dataclass(frozen=True, eq=False)
class FrequencyAnalysis:
    """Every controller's :class:`ControllerResponse`, the plan and the env they ran on."""

    env_id: str
    env_kwargs: dict
    plan: SweepPlan
    speed_m_s: float
    roughness_A_m: float
    roughness_form: str
    controllers: list

    def rows(self) -> list[dict]:
        return [r for c in self.controllers for r in c.rows()]

    def margin_rows(self) -> list[dict]:
        return [r for c in self.controllers for r in c.margin_rows()]


def _linear(policy: AnalysedPolicy, env_id: str, frequencies_hz):
    real = linear_realisation(policy.policy)
    if real is None:
        return None, False, []
    env = gym.make(env_id, **policy.env_kwargs)
    try:
        core = env.unwrapped.core
        # what the linear pod does not model: the track ahead (preview), a sensor delay line, a speed other
        # than the one the corner is linearised at (the lift's speed factor moves the equilibrium), speed profiles
        delayed = int(core.layout[tasks.L_D1]) - 1 > 0
        off_speed = abs(core.speed0 - core.vehicle.corner.nominal_speed_m_s) > 1e-9 * core.speed0
        if core.preview_steps or delayed or off_speed or policy.env_kwargs.get("speed_profile") is not None:
            return None, False, []
        try:
            loop = pod_loop(real, core.vehicle, core.actuators, core.control_dt_s, core.substeps, core.observe,
                            core.speed0)
        except ValueError:  # it reads a channel the linear pod does not model
            return None, False, []
    finally:
        env.close()
    H = {exc: linear_response(loop, frequencies_hz, exc) for exc in EXCITATIONS}
    return H, loop.exact, [loop_margins(loop, ch) for ch in MARGIN_CHANNELS]


def analyse_frequency(policies: list[AnalysedPolicy], env_id: str, env_kwargs: dict, plan: SweepPlan,
                      sensor_noise: float | None = 0.0, progress=None) -> FrequencyAnalysis:
    """The stepped sine of every policy (each on its own env arguments) and, where a policy has a linear
    realisation, its linear model on the same frequencies and its margins.

    ``env_kwargs``: the env arguments the policies were built for (each policy's own, with its
    observation mode, are in its :class:`AnalysedPolicy`). ``progress``: a callable ``progress(name)``
    told before each policy, or None.
    """
    if not policies:
        raise ValueError("analyse_frequency: no policies given")
    out = []
    for p in policies:
        if progress is not None:
            progress(p.name)
        res = run_sweep(p.policy, env_id, p.env_kwargs, plan, sensor_noise=sensor_noise)
        H, exact, margins = _linear(p, env_id, res.frequencies_hz)
        out.append(ControllerResponse(p.name, p.source, res, H, exact, margins))
    env = gym.make(env_id, **policies[0].env_kwargs)
    try:
        core = env.unwrapped.core
        speed, A, form = float(core.speed0), float(core.roughness_A_m), str(core.roughness_form)
    finally:
        env.close()
    return FrequencyAnalysis(env_id, dict(env_kwargs), plan, speed, A, form, out)
