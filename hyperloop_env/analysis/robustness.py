"""Robustness curves: Wk r.m.s. against the error of one model parameter, the controller designed for the nominal.

Each controller (or model) is built once on the nominal env; it is then evaluated, with the shared
evaluator (:func:`hyperloop_env.metrics.evaluation.rollout`, held-out seeds from
``EVAL_SEED_BASE``), on envs whose physics differ from the nominal in one parameter at a time:

========================  ===============================================================================
``m_p``                   the primary (magnet) mass of each corner, ``QuarterParams.primary_mass_kg``
``m_s``                   the body mass ``VehicleParams.body_mass_kg`` (the mounts stay where they are: L
                          pinned, I_θ unchanged, as the env's domain randomisation does)
``k_s``                   the secondary spring ``QuarterParams.secondary_stiffness_N_per_m``
``lift``                  the lift constant Λ_L (``QuarterParams.scaled(lift_coefficient=...)``: the operating
                          gap kept, so the magnetic stiffness and the load it carries scale with it)
``actuator_bandwidth``    the physical actuator's first-order bandwidth ``ActuatorParams.bandwidth_hz``
                          (no effect with ideal actuators, which have no lag)
========================  ===============================================================================

What changes is the plant, not what the controller was told: a model-based controller keeps its
nominal design, a learned policy its weights and normalisation. Where the perturbed plant is too stiff
for the env's RK4 step (a lighter primary), the run integrates it with more substeps
(:func:`integrable_env_kwargs`; the ``substeps`` column says how many).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hyperloop_env.analysis.policies import AnalysedPolicy
from hyperloop_env.metrics.evaluation import EVAL_SEED_BASE, episode_metrics, rollout
from hyperloop_env.model.params import ActuatorParams, VehicleParams

__all__ = ["PARAMETERS", "DEFAULT_ERRORS_PCT", "QUICK_ERRORS_PCT", "perturbed_env_kwargs", "RobustnessRow",
           "robustness_rows", "summary", "integrable_env_kwargs", "MAX_SUBSTEPS", "ROBUSTNESS_COLUMNS", "DEFAULT_SEEDS", "QUICK_SEEDS"]

PARAMETERS = ("m_p", "m_s", "k_s", "lift", "actuator_bandwidth")
DEFAULT_ERRORS_PCT = (-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0)
QUICK_ERRORS_PCT = (-30.0, 0.0, 30.0)
DEFAULT_SEEDS = 3
QUICK_SEEDS = 2
ROBUSTNESS_COLUMNS = ("controller", "parameter", "error_pct", "seed", "scenario", "wk_rms_m_s2", "termination",
                      "substeps")


def _actuators(env_kwargs: dict) -> ActuatorParams:
    a = env_kwargs.get("actuators", "physical")
    if isinstance(a, ActuatorParams):
        return a
    if isinstance(a, dict):
        return ActuatorParams(**a)
    return ActuatorParams(mode=a)


def perturbed_env_kwargs(env_kwargs: dict, parameter: str, error_pct: float) -> dict:
    """``env_kwargs`` with ``parameter`` multiplied by ``1 + error_pct/100`` (the pod's ``vehicle``/``actuators``)."""
    if parameter not in PARAMETERS:
        raise ValueError(f"unknown parameter {parameter!r}; choose from {', '.join(PARAMETERS)}")
    f = 1.0 + float(error_pct) / 100.0
    if not f > 0:
        raise ValueError(f"error_pct must be > -100, got {error_pct!r}")
    kw = dict(env_kwargs)
    v = kw.get("vehicle") or VehicleParams()
    if not isinstance(v, VehicleParams):
        raise ValueError(f"env_kwargs['vehicle'] must be VehicleParams, got {type(v).__name__}")
    if parameter == "actuator_bandwidth":
        a = _actuators(kw)
        kw["actuators"] = dataclasses.replace(a, bandwidth_hz=a.bandwidth_hz * f)
        return kw
    c = v.corner
    if parameter == "m_p":
        v = dataclasses.replace(v, corner=dataclasses.replace(c, primary_mass_kg=c.primary_mass_kg * f))
    elif parameter == "k_s":
        v = dataclasses.replace(v, corner=dataclasses.replace(
            c, secondary_stiffness_N_per_m=c.secondary_stiffness_N_per_m * f))
    elif parameter == "lift":
        v = dataclasses.replace(v, corner=c.scaled(lift_coefficient=f))
    else:  # m_s: the body, the mounts pinned where they are
        v = dataclasses.replace(v, body_mass_kg=v.body_mass_kg * f, suspension_spacing_m=v.spacing_m)
    kw["vehicle"] = v
    return kw


#: the finest integration the robustness run will ask for (substeps per control step)
MAX_SUBSTEPS = 64


def integrable_env_kwargs(env_id: str, env_kwargs: dict) -> dict:
    """``env_kwargs``, with more RK4 substeps where the env refuses its step for the perturbed plant.

    A lighter primary (``m_p`` −30 %) makes the damper mode faster than RK4 resolves at the nominal
    substep; the env refuses it rather than integrate it wrongly. The plant is the same with a finer
    integrator, so the substeps are doubled until the env accepts them (at most :data:`MAX_SUBSTEPS`); the
    controller is not rebuilt. Any other refusal is raised.
    """
    import gymnasium as gym

    kw = dict(env_kwargs)
    while True:
        try:
            gym.make(env_id, **kw).close()
            return kw
        except ValueError as e:
            n = int(kw.get("substeps", 4))
            if "raise substeps" not in str(e) or 2 * n > MAX_SUBSTEPS:
                raise
            kw["substeps"] = 2 * n


@dataclasses.dataclass(frozen=True)
class RobustnessRow:
    """One episode of one controller on one perturbed plant."""

    controller: str
    parameter: str
    error_pct: float
    seed: int
    scenario: str
    wk_rms_m_s2: float
    termination: str
    substeps: int = 4

    def row(self) -> dict:
        return dataclasses.asdict(self)


def robustness_rows(policy: AnalysedPolicy, env_id: str, parameters=PARAMETERS, errors_pct=DEFAULT_ERRORS_PCT,
                    seeds=None, scenario: str = "roughness", progress=None) -> list[RobustnessRow]:
    """Evaluate ``policy`` (built on the nominal env) on each perturbed plant; the nominal once, shared.

    ``seeds``: held-out evaluation seeds (default ``DEFAULT_SEEDS`` from ``EVAL_SEED_BASE``).
    ``progress(parameter, error_pct)`` is told before each evaluation, or None.
    """
    seeds = list(seeds if seeds is not None else range(EVAL_SEED_BASE, EVAL_SEED_BASE + DEFAULT_SEEDS))
    rows: list[RobustnessRow] = []
    nominal = None
    for par in parameters:
        for e in errors_pct:
            if e == 0.0 and nominal is not None:
                recs = nominal
            else:
                if progress is not None:
                    progress(par, e)
                kw = integrable_env_kwargs(env_id, perturbed_env_kwargs(policy.env_kwargs, par, e))
                recs = rollout(policy.policy, env_id, kw, scenario, seeds, name=policy.name)
                recs = (recs, int(kw.get("substeps", 4)))
                if e == 0.0:
                    nominal = recs
            for r in recs[0]:
                m = episode_metrics(r)
                rows.append(RobustnessRow(policy.name, par, float(e), int(r.seed), scenario, float(m.wk_rms_m_s2),
                                          str(r.termination), recs[1]))
    return rows


def summary(rows: list[RobustnessRow]) -> dict:
    """``{(controller, parameter): (errors, mean Wk, min, max, n terminated)}`` arrays, errors ascending."""
    out: dict = {}
    keys = sorted({(r.controller, r.parameter) for r in rows}, key=lambda k: (k[0], PARAMETERS.index(k[1])))
    for key in keys:
        sel = [r for r in rows if (r.controller, r.parameter) == key]
        errs = sorted({r.error_pct for r in sel})
        mean, lo, hi, term = [], [], [], []
        for e in errs:
            w = np.array([r.wk_rms_m_s2 for r in sel if r.error_pct == e])
            mean.append(float(np.mean(w)))
            lo.append(float(np.min(w)))
            hi.append(float(np.max(w)))
            term.append(sum(r.termination != "time_limit" for r in sel if r.error_pct == e))
        out[key] = tuple(np.array(a) for a in (errs, mean, lo, hi, term))
    return out
