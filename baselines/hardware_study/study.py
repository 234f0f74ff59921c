"""The study's work: one unit per (hardware point, controller), each written as it finishes, then points.csv.

A unit evaluates one controller at one hardware point on the held-out seeds with the shared evaluator
(:func:`hyperloop_env.benchmark.engine.evaluate_pair`, the benchmark's own path: the controller is
built by :func:`~hyperloop_env.benchmark.engine.make_baseline` on an env with the point's hardware, so
its design — LQG's Kalman filter and gain, the preview LQR's Riccati solution, the MPC's QP — is the
point's, and ``lqg`` is tuned for the point's configuration as the benchmark tunes it, through
:mod:`baselines.tuning`'s cache and auto-tuning). Besides the references:

* ``passive`` — the Table 2 secondary (zero action);
* ``passive_best`` — the secondary spring and damper re-chosen for the speed: a grid over k_s and
  b_s (b_s inside the damper's [c_min, c_max], so the zero action stays passive), the best on
  TRAINING seeds whose episodes all ran to the end with the peak travel below 0.9 × the travel
  limit, then evaluated on the held-out seeds (it does not depend on the actuator);
* ``clairvoyant`` and ``clairvoyant_bound`` — :mod:`baselines.clairvoyant` per held-out seed
  (the first ``clairvoyant_seeds``): the hindsight controller
  (:func:`baselines.clairvoyant.hindsight_controller`: the sequential QPs from the passive run's
  signs and from those of the reference with the lowest Wk on the same track, which the unit
  evaluates itself; the plan realised on the nonlinear env in closed loop, the best of a few
  deviation feedbacks, open loop included), its metrics those of that closed-loop replay
  (``qp_wk_rms_m_s2`` the plan's value on the model, ``open_loop_wk_rms_m_s2`` the best plan
  replayed open loop, and in the unit's extra the references' Wk on the same track); and the
  relaxed lower bound, its metrics those of the model's own accelerations (:func:`model_metrics`;
  no replay can apply it).

Each unit's result is a JSON file ``units/<point>__<controller>.json`` written atomically; a rerun
skips the units whose file is there (resumption), and ``points.csv`` is rewritten whole after each.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from hyperloop_env import POD_ID
from hyperloop_env.metrics.evaluation import (
    EVAL_SEED_BASE,
    NUMERIC_METRICS,
    EpisodeMetrics,
    EpisodeRecord,
    episode_metrics,
)
from hyperloop_env.metrics.stats import mean_ci
from hyperloop_env.utils.io import atomic_write_text, jsonable

from .grid import NOMINAL, POINT_FIELDS, HardwarePoint

__all__ = ["REFERENCES", "ALL_CONTROLLERS", "StudyConfig", "units_of", "run_unit", "run_units", "collect_rows",
           "write_points_csv", "model_metrics", "passive_candidates", "monotonicity_violations", "MONOTONE_FIELDS",
           "BACKENDS"]

BACKENDS = ("serial", "local", "ray")
#: the benchmark's references, built and designed per point
REFERENCES = ("lqg", "preview_lqr", "mpc")
ALL_CONTROLLERS = ("passive", "passive_best") + REFERENCES + ("clairvoyant", "clairvoyant_bound")
#: training seeds for the passive redesign (below EVAL_SEED_BASE, as every tuning's)
PASSIVE_TRAIN_SEEDS = (0, 1)


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """What every unit shares: the held-out seeds, the episode, which controllers, the scenario."""

    seeds: tuple = (EVAL_SEED_BASE + 7_500_000, EVAL_SEED_BASE + 7_500_001)
    episode_s: float = 2.0
    controllers: tuple = ALL_CONTROLLERS
    scenario: str = "roughness"
    clairvoyant_iterations: int = 12
    passive_grid: int = 3  # k_s and b_s values each
    tune: bool = True
    clairvoyant_seeds: int = 1  # the first this many of ``seeds`` (each QP costs tens of seconds)
    clairvoyant_everywhere: bool = False  # False: only in the sizing plane (150 m/s, the nominal damper)
    #: the sequential QPs' starts besides the passive run's signs: "best" (the travel-rate signs of the reference
    #: with the lowest Wk on the track), "all" (every reference's), "passive" (none)
    clairvoyant_starts: str = "best"

    def __post_init__(self):
        unknown = sorted(set(self.controllers) - set(ALL_CONTROLLERS))
        if unknown:
            raise ValueError(f"unknown controller(s) {unknown}; choose from {', '.join(ALL_CONTROLLERS)}")
        if self.clairvoyant_starts not in ("best", "all", "passive"):
            raise ValueError(f"clairvoyant_starts must be 'best', 'all' or 'passive', got {self.clairvoyant_starts!r}")
        if any(int(s) < EVAL_SEED_BASE for s in self.seeds):
            raise ValueError(f"the study's seeds are held out: each must be >= {EVAL_SEED_BASE:,}")


def units_of(points, cfg: StudyConfig) -> list[tuple[HardwarePoint, str]]:
    """Every (point, controller) unit; ``passive`` and ``passive_best`` once per speed and damper (they do not use
    the actuator: the point they are filed under is the first such, and the rows are copied to the rest); the
    clairvoyant QPs in the sizing plane only (150 m/s, the nominal damper) unless ``clairvoyant_everywhere``."""
    out = []
    first_at_speed: dict = {}
    for p in points:
        first_at_speed.setdefault((p.speed_m_s, p.damper_force_range_N, p.damper_bandwidth_hz), p)
    for p in points:
        in_plane = (p.speed_m_s, p.damper_bandwidth_hz, p.damper_force_range_N) == (
            NOMINAL.speed_m_s, NOMINAL.damper_bandwidth_hz, NOMINAL.damper_force_range_N)
        for c in cfg.controllers:
            if c.startswith("clairvoyant") and not (in_plane or cfg.clairvoyant_everywhere):
                continue
            if c in ("passive", "passive_best") and first_at_speed[(p.speed_m_s, p.damper_force_range_N,
                                                                    p.damper_bandwidth_hz)] != p:
                continue
            out.append((p, c))
    return out


def unit_file(p: HardwarePoint, controller: str) -> str:
    return f"units/{p.key}__{controller}.json"


def _one_thread():
    try:
        import numba

        numba.set_num_threads(1)
    except (ImportError, ValueError):  # pragma: no cover
        pass


def model_metrics(acc: np.ndarray, dt_s: float, name: str, seed: int, scenario: str) -> EpisodeMetrics:
    """The evaluator's metrics of a model's body accelerations ``acc`` (T, 2) (the comfort metrics; the
    signals a model does not have are NaN)."""
    T = acc.shape[0]
    nan = np.full((T, 2), np.nan)
    sig = {"body_acc_m_s2": acc, "suspension_travel_m": nan, "air_gap_m": nan, "actuator_force_N": nan,
           "damper_force_N": nan, "actuator_power_W": nan, "track_m": nan}
    rec = EpisodeRecord(controller=name, scenario=scenario, seed=int(seed), dt_s=dt_s, signals=sig,
                        pitch_rad=np.full(T, np.nan), reward=np.full(T, np.nan), termination="time_limit")
    return episode_metrics(rec)


def passive_candidates(n: int) -> list[tuple[float, float]]:
    """(k_s, b_s) pairs of the passive redesign: k_s over 0.25–1 × Table 2's, b_s over 1e4–8e4 N s/m (inside the
    default damper's [c_min, c_max] = [5e3, 8e4], so the zero action is still the passive damper)."""
    ks = np.geomspace(0.25, 1.0, n) * 8.125e5
    bs = np.geomspace(1.0e4, 8.0e4, n)
    return [(float(k), float(b)) for k in ks for b in bs]


def _passive_best(p: HardwarePoint, cfg: StudyConfig):
    from hyperloop_env.benchmark.engine import evaluate_pair
    from hyperloop_env.envs.limits import TaskConfig

    limit = TaskConfig().travel_limit_m
    best, best_wk = None, math.inf
    tried = []
    for k_s, b_s in passive_candidates(cfg.passive_grid):
        q = dataclasses.replace(p, secondary_stiffness_N_per_m=k_s, secondary_damping_N_s_per_m=b_s)
        ms, _ = evaluate_pair("passive", "passive_best", POD_ID, q.env_kwargs(cfg.episode_s), cfg.scenario,
                              list(PASSIVE_TRAIN_SEEDS), None, in_worker=True)
        ok = all(m.termination == "time_limit" for m in ms) and max(m.max_suspension_travel_m for m in ms) < 0.9 * limit
        wk = float(np.mean([m.wk_rms_m_s2 for m in ms]))
        tried.append({"k_s": k_s, "b_s": b_s, "train_wk_rms_m_s2": wk, "feasible": ok})
        if ok and wk < best_wk:
            best, best_wk = q, wk
    if best is None:
        best = p
    ms, _ = evaluate_pair("passive", "passive_best", POD_ID, best.env_kwargs(cfg.episode_s), cfg.scenario,
                          list(cfg.seeds), None, in_worker=True)
    extra = {"secondary_stiffness_N_per_m": best.secondary_stiffness_N_per_m or 8.125e5,
             "secondary_damping_N_s_per_m": best.secondary_damping_N_s_per_m or 5.04e4, "candidates": tried}
    return ms, extra


def _clairvoyant(p: HardwarePoint, cfg: StudyConfig, controller: str):
    from baselines.clairvoyant import clairvoyant, episode_track, hindsight_controller
    from hyperloop_env.benchmark.engine import evaluate_pair

    kw = p.env_kwargs(cfg.episode_s)
    ms, per_seed = [], []
    refs = [c for c in REFERENCES if c in cfg.controllers] if cfg.clairvoyant_starts != "passive" else []
    for s in cfg.seeds[: max(1, cfg.clairvoyant_seeds)]:
        if controller == "clairvoyant":
            # the references on this track (the benchmark's own path, as their units): their Wk beside the
            # clairvoyant's, and the signs of their travel rate as starts of the sequential QPs
            ref_wk, ref_rec = {}, {}
            for r in refs:
                rm, rr = evaluate_pair(r, r, POD_ID, kw, cfg.scenario, [s], None, in_worker=True)
                ref_wk[r], ref_rec[r] = rm[0].wk_rms_m_s2, rr[0]
            if cfg.clairvoyant_starts == "best" and ref_wk:
                best = min(ref_wk, key=ref_wk.get)
                ref_rec = {best: ref_rec[best]}
            hc = hindsight_controller(POD_ID, kw, cfg.scenario, s, start_records=ref_rec,
                                      iterations=cfg.clairvoyant_iterations, eps=1e-3)
            res, m = hc["result"], hc["metrics"]
            _, vehicle, _, dt, _, _ = episode_track(POD_ID, kw, cfg.scenario, s)
            acc = np.diff(res.states @ _corner_velocity_rows(vehicle, res.states.shape[1]).T, axis=0) / dt
            model_m = model_metrics(acc, dt, controller, s, cfg.scenario)
            per_seed.append({"seed": int(s), "qp_wk_rms_m_s2": hc["qp_wk_rms_m_s2"],
                             "best_qp_wk_rms_m_s2": hc["best_qp_wk_rms_m_s2"],
                             "model_wk_rms_m_s2": model_m.wk_rms_m_s2,
                             "open_loop_wk_rms_m_s2": hc["open_loop_wk_rms_m_s2"],
                             "closed_loop_wk_rms_m_s2": m.wk_rms_m_s2, "start": hc["start"],
                             "effort_weight": hc["effort"], "travel_weight": hc["travel_weight"],
                             "references_wk_rms_m_s2": ref_wk, "replays": hc["replays"],
                             "iterations": res.iterations, "history": res.history, "status": res.status,
                             "starts": {k: {"qp_wk_rms_m_s2": v.wk_rms_m_s2, "iterations": v.iterations}
                                        for k, v in (res.by_start or {}).items()}})
            ms.append(m)
            continue
        heights, vehicle, act, dt, travel, floor = episode_track(POD_ID, kw, cfg.scenario, s)
        # the relaxed QP at the module's default tolerance (its value is the bound); no env can apply it: its
        # metrics are the model's own accelerations'
        res = clairvoyant(heights, vehicle, act, dt, mode="relaxed", travel_limit_m=travel, gap_floor_m=floor)
        acc = np.diff(res.states @ _corner_velocity_rows(vehicle, res.states.shape[1]).T, axis=0) / dt
        m = model_metrics(acc, dt, controller, s, cfg.scenario)
        simulated = m.wk_rms_m_s2
        # the bound is OSQP's objective (the relaxed actions simulated on the model drift above it with a large
        # actuator: 0.21 against 0.017 at 50 kN); the row's other metrics stay the simulated plan's (diagnostic)
        m = dataclasses.replace(m, wk_rms_m_s2=float(res.objective_wk_rms_m_s2))
        per_seed.append({"seed": int(s), "qp_wk_rms_m_s2": res.objective_wk_rms_m_s2,
                         "model_wk_rms_m_s2": simulated, "iterations": res.iterations, "history": res.history,
                         "status": res.status})
        ms.append(m)
    return ms, {"qp": per_seed}


def _corner_velocity_rows(vehicle, n):
    L2 = 0.5 * vehicle.spacing_m
    rows = np.zeros((2, n))
    rows[:, 1] = 1.0
    rows[0, 3], rows[1, 3] = L2, -L2
    return rows


def run_unit(p: HardwarePoint, controller: str, cfg: StudyConfig) -> dict:
    """Evaluate one unit; returns its JSON-able result (per-seed metric rows, the mean PSD, extras, seconds)."""
    _one_thread()
    old = os.environ.get("HYPERLOOP_ENV_LQR_AUTOTUNE")
    if not cfg.tune:
        os.environ["HYPERLOOP_ENV_LQR_AUTOTUNE"] = "0"
    try:
        return _run_unit(p, controller, cfg)
    finally:
        if old is None:
            os.environ.pop("HYPERLOOP_ENV_LQR_AUTOTUNE", None)
        else:
            os.environ["HYPERLOOP_ENV_LQR_AUTOTUNE"] = old


def _run_unit(p: HardwarePoint, controller: str, cfg: StudyConfig) -> dict:
    import warnings

    import baselines  # noqa: F401  (registers the controllers in the worker)
    from hyperloop_env.benchmark.engine import evaluate_pair

    t0, c0 = time.perf_counter(), time.process_time()
    extra: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an untuned lqg says so once per design; the unit records cfg.tune
        if controller in ("passive",) + REFERENCES:
            ms, _ = evaluate_pair(controller, controller, POD_ID, p.env_kwargs(cfg.episode_s), cfg.scenario,
                                  list(cfg.seeds), None, in_worker=True)
        elif controller == "passive_best":
            ms, extra = _passive_best(p, cfg)
        else:
            ms, extra = _clairvoyant(p, cfg, controller)
    psd_f = ms[0].psd_frequencies_hz
    psd = np.mean([m.psd_g2_per_hz for m in ms], axis=0) if psd_f is not None and len(psd_f) else np.zeros(0)
    return {"point": dataclasses.asdict(p), "controller": controller, "rows": [m.row() for m in ms],
            "psd_frequencies_hz": [] if psd_f is None else list(map(float, psd_f)),
            "psd_g2_per_hz": list(map(float, psd)),
            "extra": extra, "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
            "episode_s": cfg.episode_s,
            "seeds": list(map(int, cfg.seeds)), "tuned": bool(cfg.tune)}


def run_units(units, cfg: StudyConfig, backend: str = "local", max_workers: int | None = None,
              address: str | None = None, on_done=None) -> None:
    """Run ``units`` on ``backend``, calling ``on_done(point, controller, result)`` as each finishes."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    if backend == "serial" or not units:
        for p, c in units:
            on_done(p, c, run_unit(p, c, cfg))
        return
    if backend == "local":
        import concurrent.futures as cf
        import multiprocessing as mp

        # spawn: numba's OpenMP layer must not be forked (hyperloop_env.model.physics)
        with cf.ProcessPoolExecutor(max_workers=max_workers or os.cpu_count() or 1,
                                    mp_context=mp.get_context("spawn")) as pool:
            futs = {pool.submit(run_unit, p, c, cfg): (p, c) for p, c in units}
            for f in cf.as_completed(futs):
                p, c = futs[f]
                on_done(p, c, f.result())
        return
    import ray

    if address:
        ray.init(address=address, ignore_reinit_error=True)
    else:
        ray.init(num_cpus=max_workers, include_dashboard=False, ignore_reinit_error=True)
    task = ray.remote(num_cpus=1)(run_unit)
    refs = {task.remote(p, c, cfg): (p, c) for p, c in units}
    waiting = list(refs)
    while waiting:
        ready, waiting = ray.wait(waiting, num_returns=1)
        for r in ready:
            p, c = refs[r]
            on_done(p, c, ray.get(r))


def collect_rows(results: list[dict], points) -> list[dict]:
    """points.csv's rows: one per (point, controller), the means over seeds of every evaluator metric, the
    Wk's 95 % CI half width, and the study's own columns. ``passive``/``passive_best`` rows are copied to every
    point that shares their speed and damper."""
    by = {}
    for r in results:
        by[(HardwarePoint(**r["point"]), r["controller"])] = r
    out = []
    for p in points:
        for (q, c), r in sorted(by.items(), key=lambda kv: ALL_CONTROLLERS.index(kv[0][1])):
            shared = c in ("passive", "passive_best") and (q.speed_m_s, q.damper_force_range_N,
                                                           q.damper_bandwidth_hz) == (
                p.speed_m_s, p.damper_force_range_N, p.damper_bandwidth_hz)
            if q != p and not shared:
                continue
            row = dict(p.row())
            row["controller"] = c
            rows = r["rows"]
            row["n_seeds"] = len(rows)
            for k in NUMERIC_METRICS:
                if k in ("seed",):
                    continue
                vals = np.array([x.get(k, math.nan) for x in rows], dtype=float)
                row[k] = float(np.mean(vals)) if vals.size else math.nan
            _, half = mean_ci(np.array([x["wk_rms_m_s2"] for x in rows], dtype=float))
            row["wk_rms_ci95_m_s2"] = half
            row["wk_rms_by_seed"] = ";".join(f"{int(x['seed'])}:{float(x['wk_rms_m_s2']):.6g}" for x in rows)
            row["ended_early"] = int(sum(x["termination"] != "time_limit" for x in rows))
            qp = r["extra"].get("qp") if isinstance(r["extra"], dict) else None
            row["qp_wk_rms_m_s2"] = float(np.mean([x["qp_wk_rms_m_s2"] for x in qp])) if qp else math.nan
            row["qp_status"] = ";".join(sorted({x["status"] for x in qp})) if qp else ""
            for k in ("open_loop_wk_rms_m_s2", "closed_loop_wk_rms_m_s2"):
                vals = [x[k] for x in qp or () if k in x]
                row[k] = float(np.mean(vals)) if vals else math.nan
            row["clairvoyant_start"] = ";".join(sorted({str(x["start"]) for x in qp or () if "start" in x}))
            row["secondary_stiffness_N_per_m"] = r["extra"].get("secondary_stiffness_N_per_m", 8.125e5)
            row["secondary_damping_N_s_per_m"] = r["extra"].get("secondary_damping_N_s_per_m", 5.04e4)
            row["episode_s"] = r["episode_s"]
            row["tuned"] = r["tuned"]
            out.append(row)
    return out


#: the hardware a controller can only gain from: more force, a faster actuator, a faster damper
MONOTONE_FIELDS = ("force_limit_N", "bandwidth_hz", "damper_bandwidth_hz")


def _by_seed(row) -> dict:
    text = row.get("wk_rms_by_seed") or ""
    return {int(k): float(v) for k, v in (kv.split(":") for kv in text.split(";") if kv)}


#: the controllers the sanity check holds to it: the references, re-designed per point (the clairvoyant QPs are an
#: iterated heuristic and a solver-tolerance-bound relaxation: their rises are reported apart, not as redesign bugs)
CHECKED = ("lqg", "preview_lqr", "mpc")


def monotonicity_violations(rows: list[dict], rel_tol: float = 0.01, controllers=CHECKED) -> list[dict]:
    """Pairs of rows of one controller that differ in one of :data:`MONOTONE_FIELDS` only, where the larger
    value's Wk is above the smaller's by more than the seeds' CI: the 95 % Student-t interval of the paired
    per-seed differences (:func:`hyperloop_env.metrics.stats.paired_difference`; the same tracks at both points),
    or ``rel_tol`` of the value with a single seed. A rise is a redesign bug: the better hardware could at least
    have been driven like the worse one."""
    from hyperloop_env.metrics.stats import paired_difference

    out = []
    for i, a in enumerate(rows):
        for b in rows[i + 1:]:
            if a["controller"] != b["controller"] or a["controller"] not in controllers:
                continue
            diff = [k for k in POINT_FIELDS if a[k] != b[k]]
            if len(diff) != 1 or diff[0] not in MONOTONE_FIELDS:
                continue
            lo, hi = (a, b) if a[diff[0]] < b[diff[0]] else (b, a)
            sl, sh = _by_seed(lo), _by_seed(hi)
            common = sorted(set(sl) & set(sh))
            if len(common) >= 2:
                d = paired_difference([sh[k] for k in common], [sl[k] for k in common])
                rise, tol = d.mean_difference, d.half_width
            else:
                rise, tol = hi["wk_rms_m_s2"] - lo["wk_rms_m_s2"], rel_tol * abs(lo["wk_rms_m_s2"])
            if rise > tol:
                out.append({"controller": a["controller"], "field": diff[0], "from": lo[diff[0]], "to": hi[diff[0]],
                            "at": {k: lo[k] for k in POINT_FIELDS if k != diff[0]},
                            "wk_rms_m_s2": (lo["wk_rms_m_s2"], hi["wk_rms_m_s2"]), "rise": rise, "tolerance": tol})
    return out


def write_points_csv(path: Path, rows: list[dict]) -> None:
    """points.csv, written whole (atomically)."""
    if not rows:
        atomic_write_text(path, "")
        return
    fields = list(POINT_FIELDS) + ["controller"] + [k for k in rows[0] if k not in POINT_FIELDS and k != "controller"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(path, buf.getvalue())


def read_unit(path: Path) -> dict:
    return json.loads(Path(path).read_text())


def unit_text(result: dict) -> str:
    return json.dumps(jsonable(result), indent=1)
