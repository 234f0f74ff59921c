"""The clairvoyant of one env episode: its track, the hindsight controller, and the benchmark's cached ``--bound``.

:func:`episode_track` reads the guideway under the corners and the hardware and limits the env
builds; :func:`hindsight_controller` solves the sequential QPs on them (:mod:`.qp`) and realises
the plan on the nonlinear env (:mod:`.realisation`); :func:`clairvoyant_for_env` solves both QPs
and replays them open loop. :func:`episode_clairvoyant` is the benchmark's ``--bound``
(:func:`register` puts it in :mod:`hyperloop_env.plugins`, :func:`applies` says where it
applies), cached on disk per episode.
"""

from __future__ import annotations

import math

import numpy as np

from .qp import clairvoyant, clairvoyant_model, signs_from_record
from .realisation import REPLAY_GAINS, hindsight_replay, replay

__all__ = ["episode_track", "PITCH_MARGIN", "pitch_limit", "hindsight_controller", "clairvoyant_for_env",
           "EPISODE_CLAIRVOYANT_VERSION", "EPISODE_ITERATIONS", "EPISODE_START_REFERENCE", "applies",
           "episode_clairvoyant", "register"]


def episode_track(env_id: str, env_kwargs: dict | None, scenario: str, seed: int):
    """The guideway heights (T+1, 2) under the corners of episode ``seed`` (the env's own track) and the env's
    settings: (heights, vehicle, actuators, dt, travel limit, gap floor)."""
    import gymnasium as gym

    kw = dict(env_kwargs or {})
    kw["scenario"] = scenario
    env = gym.make(env_id, **kw)
    try:
        env.reset(seed=int(seed))
        core = env.unwrapped.core
        if core.n_corners != 2:
            raise ValueError("clairvoyant: the bound is for the pod (two corners)")
        track = core.tracks[0]
        T = core.episode_steps(env.spec.max_episode_steps if env.spec is not None else None)
        dt = core.control_dt_s
        t = dt * np.arange(T + 1)
        x = core.speed0 * t  # the speed loop holds V (the surge error is micrometres)
        L2 = 0.5 * core.vehicle.spacing_m
        heights = np.stack([track.elevation(x + L2), track.elevation(x - L2)], axis=1)
        h0 = core.vehicle.corner_params.equilibrium_gap_m
        return heights, core.vehicle, core.actuators, dt, core.task.travel_limit_m, core.task.min_gap_m - h0
    finally:
        env.close()


#: the share of the env's pitch limit the hindsight controller's QPs may use (the rest is the replay's margin)
PITCH_MARGIN = 0.8


def pitch_limit(env_id: str, env_kwargs: dict | None) -> float:
    """The env's episode-end pitch limit ``max_pitch_rad`` [rad]."""
    import gymnasium as gym

    env = gym.make(env_id, **dict(env_kwargs or {}))
    try:
        return float(env.unwrapped.core.task.max_pitch_rad)
    finally:
        env.close()


def hindsight_controller(env_id: str, env_kwargs: dict | None, scenario: str, seed: int,
                         start_records: dict | None = None, iterations: int = 8, eps: float = 1e-3,
                         gains=REPLAY_GAINS) -> dict:
    """The clairvoyant controller of one episode: the sequential QPs (from the passive run's signs and from each
    record of ``start_records``, ``{name: EpisodeRecord}`` of other controllers on the same episode), realised on
    the nonlinear env by :func:`hindsight_replay`.

    Returns ``{"metrics", "record", "result", "qp_wk_rms_m_s2", "open_loop_wk_rms_m_s2", "start", "effort",
    "replays"}``: the chosen replay's metrics (what a hindsight controller reaches on the pod: feasible, not a
    bound), the QP value of the chosen chain and the open-loop replay of the best QP chain.
    """
    heights, vehicle, act, dt, travel, floor = episode_track(env_id, env_kwargs, scenario, seed)
    T = heights.shape[0] - 1
    starts = [(k, signs_from_record(r, T)) for k, r in (start_records or {}).items()]
    res = clairvoyant(heights, vehicle, act, dt, mode="sequential", iterations=iterations, travel_limit_m=travel,
                      gap_floor_m=floor, eps=eps, start_signs=starts,
                      pitch_limit_rad=PITCH_MARGIN * pitch_limit(env_id, env_kwargs))
    model = clairvoyant_model(vehicle, act, dt)
    m, rec, table = hindsight_replay(res, model, env_id, env_kwargs, scenario, seed, "clairvoyant",
                                     vehicle.spacing_m, act.damper_time_constant_s, gains)
    chosen = min((t for t in table if t["wk_rms_m_s2"] == m.wk_rms_m_s2), key=lambda t: t["qp_wk_rms_m_s2"])
    ol = [t["wk_rms_m_s2"] for t in table if t["start"] == res.start and t["effort"] == 0.0]
    return {"metrics": m, "record": rec, "result": res, "qp_wk_rms_m_s2": chosen["qp_wk_rms_m_s2"],
            "best_qp_wk_rms_m_s2": res.wk_rms_m_s2, "open_loop_wk_rms_m_s2": ol[0] if ol else math.nan,
            "start": chosen["start"], "effort": chosen["effort"], "travel_weight": chosen["travel_weight"],
            "replays": table}


def clairvoyant_for_env(env_id: str, env_kwargs: dict | None, scenario: str, seed: int,
                        modes=("relaxed", "sequential"), iterations: int = 6, do_replay: bool = True) -> dict:
    """Both QPs on episode ``seed`` of the env, and (``do_replay``) their open-loop replays on the nonlinear env.

    Returns ``{mode: {"qp_wk_rms_m_s2", "result", "replay"}}`` (replay: :class:`EpisodeMetrics` or None).
    """
    heights, vehicle, act, dt, travel, floor = episode_track(env_id, env_kwargs, scenario, seed)
    out = {}
    for mode in modes:
        res = clairvoyant(heights, vehicle, act, dt, mode=mode, iterations=iterations, travel_limit_m=travel,
                          gap_floor_m=floor)
        rep = replay(res.actions, env_id, env_kwargs, scenario, seed, f"clairvoyant_{mode}") if do_replay else None
        out[mode] = {"qp_wk_rms_m_s2": res.wk_rms_m_s2, "result": res, "replay": rep}
    return out


# --- the benchmark's --bound: the clairvoyant of one evaluated episode, cached --------------------------------------

#: bump when what :func:`episode_clairvoyant` computes changes (its cache entries are then recomputed)
EPISODE_CLAIRVOYANT_VERSION = 1
#: the sequential QPs' chain length in :func:`episode_clairvoyant`
EPISODE_ITERATIONS = 8
#: the reference whose travel-rate signs start a second chain of QPs (besides the passive run's)
EPISODE_START_REFERENCE = "preview_lqr"


def applies(env_id: str, env_kwargs: dict | None) -> tuple[bool, str]:
    """(whether :func:`episode_clairvoyant` applies to episodes of this env, why not): the pod (two corners) with
    physical actuators, at a constant speed, without domain randomisation (the QP's model is the nominal pod)."""
    import gymnasium as gym

    kw = dict(env_kwargs or {})
    if kw.get("speed_profile") not in (None, "constant"):
        return False, "a speed profile (the QP's model holds the speed)"
    if kw.get("domain_randomization"):
        return False, "domain randomisation (the QP's model is the nominal pod)"
    try:
        env = gym.make(env_id, **kw)
    except Exception as e:  # noqa: BLE001 - an env the bound cannot build is one it does not apply to
        return False, f"the env could not be built ({type(e).__name__}: {e})"
    try:
        core = getattr(env.unwrapped, "core", None)
        if core is None or getattr(core, "n_corners", 0) != 2:
            return False, "not the pod (the QP is the two-corner pod's)"
        if core.actuators.mode != "physical":
            return False, (f"{core.actuators.mode!r} actuators (the QP is for physical ones: force limit, lags, "
                           "dissipative damper)")
        return True, ""
    finally:
        env.close()


def _cache_path(env_id, env_kwargs, scenario, seed):
    """The cache file of one episode's :func:`episode_clairvoyant` (a Path)."""
    import hashlib
    import json
    from pathlib import Path

    from ..tuning import user_cache_path

    # what the episode resolves to, not only what was asked: the track itself and the hardware and limits the env
    # builds (a change of the env's defaults must not serve an old entry)
    heights, vehicle, act, dt, travel, floor = episode_track(env_id, env_kwargs, scenario, seed)
    resolved = {"track_sha256": hashlib.sha256(np.ascontiguousarray(heights, dtype=np.float64).tobytes()).hexdigest(),
                "vehicle": repr(vehicle), "actuators": repr(act), "dt_s": float(dt), "travel_limit_m": travel,
                "gap_floor_m": floor}
    ident = {"env_id": env_id, "env_kwargs": env_kwargs or {}, "scenario": scenario, "seed": int(seed),
             "version": EPISODE_CLAIRVOYANT_VERSION, "iterations": EPISODE_ITERATIONS,
             "start": EPISODE_START_REFERENCE, "gains": REPLAY_GAINS, "resolved": resolved}
    text = json.dumps(ident, sort_keys=True, default=repr, separators=(",", ":"))
    key = hashlib.sha256(text.encode()).hexdigest()[:20]
    return Path(user_cache_path()).parent / "clairvoyant" / f"{key}.json"


def episode_clairvoyant(env_id: str, env_kwargs: dict | None, scenario: str, seed: int, cache: bool = True) -> dict:
    """The clairvoyant controller of one benchmark episode, for :func:`hyperloop_env.plugins.register_clairvoyant`.

    :func:`hindsight_controller` with the passive run's and ``preview_lqr``'s (:data:`EPISODE_START_REFERENCE`)
    travel-rate signs as the starts, :data:`EPISODE_ITERATIONS` QPs a chain, realised on the nonlinear env with the
    deviation feedbacks of :data:`REPLAY_GAINS`. Returns ``{"applies", "reason", "wk_rms_m_s2" (the replay on the
    env: a feasible hindsight controller, not a certified bound), "qp_wk_rms_m_s2", "open_loop_wk_rms_m_s2",
    "termination", "start", "seconds"}``. Cached on disk (the user cache's ``clairvoyant/``, as
    :mod:`baselines.tuning`'s) keyed by the env id, every env argument, the scenario, the seed, what they resolve to
    (a hash of the episode's track, the vehicle, actuators, step and limits the env builds) and this procedure's
    settings; ``cache=False`` computes it anew (and does not store it).
    """
    import json
    import time
    import warnings

    from hyperloop_env.utils.io import atomic_write_text

    ok, why = applies(env_id, env_kwargs)
    if not ok:
        return {"applies": False, "reason": why}
    path = _cache_path(env_id, env_kwargs, scenario, seed)
    if cache and path.is_file():
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):  # a damaged entry: computed again
            pass
    import gymnasium as gym

    from hyperloop_env import plugins
    from hyperloop_env.metrics.evaluation import rollout

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        entry = plugins.controller_entry(EPISODE_START_REFERENCE)
        env = gym.make(env_id, **entry.env_kwargs_for(env_kwargs))
        try:
            ref = plugins.make_controller(EPISODE_START_REFERENCE, env)
        finally:
            env.close()
        rec = rollout(ref, env_id, env_kwargs, scenario, [int(seed)], name=EPISODE_START_REFERENCE)[0]
        hc = hindsight_controller(env_id, env_kwargs, scenario, seed, start_records={EPISODE_START_REFERENCE: rec},
                                  iterations=EPISODE_ITERATIONS)
    m = hc["metrics"]
    out = {"applies": True, "reason": "", "seed": int(seed), "scenario": scenario,
           "wk_rms_m_s2": float(m.wk_rms_m_s2), "termination": m.termination,
           "qp_wk_rms_m_s2": float(hc["qp_wk_rms_m_s2"]), "open_loop_wk_rms_m_s2": float(hc["open_loop_wk_rms_m_s2"]),
           "start": hc["start"], "effort_weight": hc["effort"], "travel_weight": hc["travel_weight"],
           "mean_actuator_power_W": float(m.mean_actuator_power_W), "seconds": time.perf_counter() - t0}
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(out, indent=1))
    return out


def register() -> None:
    """Register :func:`episode_clairvoyant` in :mod:`hyperloop_env.plugins` (the benchmark's ``--bound``)."""
    from hyperloop_env import plugins

    plugins.register_clairvoyant(episode_clairvoyant)
