"""The shared evaluator: one code path for every controller, classical or learned.

A policy is anything with SB3's ``predict(obs, state=None, episode_start=None,
deterministic=True)``. :func:`rollout` runs it on a batch of seeded episodes of one
scenario (a native vector env, pod i seeded with seeds[i], so every controller
sees the same tracks), records the physical signals from ``info`` (it never reaches
into the env's state), and :func:`episode_metrics` turns each record into an
:class:`EpisodeMetrics` (data with units; plotting lives in :mod:`.report`).

Metric conventions
------------------
* Body acceleration: both corners pooled (the quarter has one); RMS and peak of the
  raw signal; ISO 2631-1 Wk- and ISO 2631-4 / EN 12299 Wb-weighted RMS (filtered from
  rest over the whole episode; the comfort class is ISO 2631-1's, from Wk); Sperling Wz
  from the Welch PSD.
* EN 12299 continuous comfort C_Cz (:func:`hyperloop_env.metrics.criteria.continuous_comfort`):
  the Wb-weighted RMS over a moving 5 s window, corners pooled like the RMS; the metric
  is its maximum over the episode. A 5 s episode (the default) has one window, so it
  equals the Wb RMS; a shorter one has none (NaN).
* Safe-RL cost (``info["cost"]``, Safety-Gymnasium's convention, >= 0 per step): the sum
  over the episode and the number of steps with cost > 0. An env that provides no cost
  gives NaN for both, not 0: absent is not the same as safe.
* PSD: Welch, Hann window, 50 % overlap, 4 s segments clipped to the episode
  (:func:`hyperloop_env.metrics.spectra.welch_psd`), averaged over the corners, in g²/Hz;
  compared with the UTACV curve over 0.5–20 Hz (worst ratio, and the highest
  frequency up to which the curve holds).
* Mean actuator power (``mean_actuator_power_W``, as it always was): the mean of the
  control-step samples of |F_a (ż_p − ż_s)| (what the actuator must supply or absorb), summed
  over the corners. A sample at the end of each step is not the step's mean: on a random
  command it read 15 % high (``tests/metrics/test_energy.py``). The power metrics beside it
  are pod totals (both corners) of the physics' step means (``info["actuator_power_mean_W"]``,
  ``…abs_power_mean_W``, ``damper_power_mean_W``: trapezoid over the RK4 substeps, within
  1 % of the exact means): the mean |power| (``mean_actuator_abs_power_W``), the mean signed
  power Σ F_a (ż_p − ż_s) (what the actuator puts into the suspension net of what it takes
  back; > 0 when it feeds the damper), the damper's dissipated power Σ F_b (ż_s − ż_p) (≥ 0 in
  physical mode, where it only dissipates; F_b on the primary), and the actuator's energy per
  km of guideway, ``∫ Σ |P| dt`` over the distance run at the run's own speed (1000 × mean
  |P| / mean speed, J/km). The peak is of the end-of-step samples of Σ |F_a (ż_p − ż_s)| (what
  the supply must deliver at once; a sample, so at most the true peak). Without the step-mean
  signals (another env) these are NaN. ``tests/metrics/test_energy.py`` closes the energy
  balance (actuator and guideway work = damper dissipation + change of stored energy) over
  an episode within 1 %.
* Actuator saturation fraction: the fraction of (step, corner) pairs whose primary
  actuator command (action channels 0 and 2, in [-1, 1] units) is at its bound,
  ``|a| ≥ 0.999``, from the recorded actions alone, so it means the same for every
  controller; NaN when no actions were recorded.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from hyperloop_env.metrics import criteria, spectra, stats

__all__ = ["MAX_SEEDS", "parse_seed_spec", "EpisodeRecord", "EpisodeMetrics", "rollout", "episode_metrics", "evaluate", "summarize",
           "actuator_saturation_fraction", "damper_hf_power_share", "actuator_command_bias", "power_metrics",
           "EVAL_SEED_BASE"]

#: evaluation seeds start here; training seeds stay below (disjoint by construction)
EVAL_SEED_BASE = 1_000_000

_RECORD_KEYS = ("body_acc_m_s2", "suspension_travel_m", "air_gap_m", "actuator_force_N", "damper_force_N",
                "actuator_power_W", "track_m")
#: recorded when the env's ``info`` has them (the power metrics need them)
_OPTIONAL_KEYS = ("actuator_power_mean_W", "actuator_abs_power_mean_W", "damper_power_mean_W", "speed_m_s")


#: the most seeds one seed list (``A-B``, ``A,B,C``) or count may name: checked before a list is built
MAX_SEEDS = 10_000


def parse_seed_spec(text: str, max_seeds: int = MAX_SEEDS) -> list[int] | int:
    """The seed grammar shared by the CLIs: ``A-B`` or ``A,B,C`` give a list of seeds,
    a bare ``N`` gives the int N (each CLI says what a count means, and bounds it). ValueError if
    malformed, or if a list would hold more than ``max_seeds`` seeds (checked before it is built;
    the message says "more than")."""
    text = text.strip()
    if "," in text:
        parts = [s for s in text.split(",") if s.strip()]
        if len(parts) > max_seeds:
            raise ValueError(f"{text[:40]}...: {len(parts):,} seeds is more than the limit of {max_seeds:,}")
        seeds = [int(s) for s in parts]
    elif "-" in text[1:]:
        a, b = text.split("-", 1)
        a, b = int(a), int(b)
        if b - a + 1 > max_seeds:
            raise ValueError(f"{text}: {b - a + 1:,} seeds is more than the limit of {max_seeds:,}")
        seeds = list(range(a, b + 1))
    else:
        n = int(text)
        if n < 1:
            raise ValueError(f"a seed count must be >= 1, got {n}")
        return n
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    return seeds


@dataclass
class EpisodeRecord:
    """Signals of one episode, sampled at the control rate. Arrays are (T, n_corners) unless noted.

    ``cost`` is ``info["cost"]`` per step, shape (T,); None when the env provides no cost
    (NaN at any step where it was missing). ``actions`` are the actions the policy gave,
    shape (T, n_act) (per corner ``[actuator, damper]``, in [-1, 1] units before the env clips).
    ``signals`` holds (T, n_corners) arrays, except ``speed_m_s`` (T,) (the pod's surge speed);
    it and the step-mean powers are there only where the env's ``info`` had them.
    """

    controller: str
    scenario: str
    seed: int
    dt_s: float
    signals: dict
    pitch_rad: np.ndarray  # (T,)
    reward: np.ndarray  # (T,)
    termination: str | None
    cost: np.ndarray | None = None  # (T,)
    actions: np.ndarray | None = None  # (T, n_act)

    @property
    def length(self) -> int:
        return int(self.reward.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        return self.dt_s * np.arange(1, self.length + 1)


@dataclass
class EpisodeMetrics:
    """Metrics of one episode. Field names carry the units."""

    controller: str
    scenario: str
    seed: int
    rms_body_acc_m_s2: float
    peak_body_acc_m_s2: float
    wk_rms_m_s2: float
    wb_rms_m_s2: float
    en12299_ccz_m_s2: float
    iso2631_class: str
    sperling_wz: float
    utacv_worst_ratio: float
    utacv_worst_frequency_hz: float
    utacv_met_up_to_hz: float
    max_suspension_travel_m: float
    min_air_gap_m: float
    contact: bool
    termination: str
    rms_actuator_force_N: float
    peak_actuator_force_N: float
    mean_actuator_power_W: float
    rms_damper_force_N: float
    peak_pitch_deg: float
    total_reward: float
    total_cost: float  # NaN when the env provides no info["cost"]
    cost_violation_steps: float  # a count; float so that "no cost signal" can be NaN
    episode_length_s: float
    actuator_saturation_fraction: float = math.nan  # of the steps x corners with |actuator action| >= 0.999
    damper_hf_power_share: float = math.nan  # of the damper command's (mean-removed) power above 20 Hz
    actuator_command_bias: float = math.nan  # |time mean| of the actuator command (action units), mean over corners
    mean_actuator_abs_power_W: float = math.nan  # time mean of Σ_corners |F_a (ż_p − ż_s)| (step means)
    mean_actuator_signed_power_W: float = math.nan  # time mean of Σ_corners F_a (ż_p − ż_s)
    peak_actuator_power_W: float = math.nan  # max over the step-end samples of Σ_corners |F_a (ż_p − ż_s)|
    mean_damper_power_W: float = math.nan  # time mean of Σ_corners F_b (ż_s − ż_p): dissipated (>= 0 if passive)
    actuator_energy_J_per_km: float = math.nan  # ∫ Σ_corners |F_a (ż_p − ż_s)| dt per km of guideway run
    psd_frequencies_hz: np.ndarray = field(repr=False, default=None)
    psd_g2_per_hz: np.ndarray = field(repr=False, default=None)

    def row(self) -> dict:
        """Scalar fields only (for CSV/JSON)."""
        d = dataclasses.asdict(self)
        d.pop("psd_frequencies_hz")
        d.pop("psd_g2_per_hz")
        return d


NUMERIC_METRICS = tuple(
    f.name for f in dataclasses.fields(EpisodeMetrics)
    if f.type in ("float", float) and f.name not in ("psd_frequencies_hz", "psd_g2_per_hz")
)


def _check_policy(policy):
    if not callable(getattr(policy, "predict", None)):
        raise TypeError(f"policy must have a predict(obs, state, episode_start, deterministic) method, got {policy!r}")


def rollout(policy, env_id: str, env_kwargs: dict | None, scenario: str, seeds, name: str = "policy",
            deterministic: bool = True) -> list[EpisodeRecord]:
    """Run ``policy`` for one episode per seed on ``scenario``; return the records.

    The episodes run side by side in the native vector env (pod i seeded with
    ``seeds[i]``), which gives exactly the single env's trajectories for those seeds.
    A policy with an ``observe`` attribute ("state"/"sensors") gets that observation
    mode, and one with an ``env_overrides`` dict (observation arguments such as
    ``preview_s``) gets those; the tracks do not depend on them.
    """
    _check_policy(policy)
    seeds = [int(s) for s in seeds]
    kw = dict(env_kwargs or {})
    kw["scenario"] = scenario
    observe = getattr(policy, "observe", None)
    if observe is not None:
        kw["observe"] = observe
    # what else the policy needs of its env (e.g. guideway preview: {"preview_s": 0.5}); the tracks do not
    # depend on the observation
    kw.update(getattr(policy, "env_overrides", None) or {})
    venv = gym.make_vec(env_id, num_envs=len(seeds), vectorization_mode="vector_entry_point", **kw)
    try:
        return _rollout_vec(policy, venv, scenario, seeds, name, deterministic)
    finally:
        venv.close()


def _step_cost(info, n: int) -> np.ndarray | None:
    """``info["cost"]`` of one vector step as a float array (n,), or None when the env has none."""
    c = info.get("cost")
    if c is None:
        return None
    return np.broadcast_to(np.asarray(c, dtype=np.float64).reshape(-1), (n,))


def _rollout_vec(policy, venv, scenario, seeds, name, deterministic):
    env = venv.unwrapped
    n = len(seeds)
    T = int(env.max_episode_steps)
    obs, info = venv.reset(seed=seeds)
    n_c = info["body_acc_m_s2"].shape[1]
    keys = _RECORD_KEYS + tuple(k for k in _OPTIONAL_KEYS if k in info)
    buf = {k: np.zeros((T, n, n_c)) if np.ndim(info[k]) > 1 else np.zeros((T, n)) for k in keys}
    acts = None  # (T, n, n_act), allocated at the first action
    pitch = np.zeros((T, n))
    rew = np.zeros((T, n))
    cost = np.full((T, n), np.nan)
    has_cost = False
    lengths = np.full(n, T)
    reasons: list[str | None] = [None] * n
    alive = np.ones(n, dtype=bool)
    episode_start = np.ones(n, dtype=bool)
    if hasattr(policy, "reset"):
        policy.reset()
    state = None
    for t in range(T):
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(n, -1)
        if acts is None:
            acts = np.zeros((T, n, action.shape[1]), dtype=np.float32)
        acts[t] = action
        obs, r, term, trunc, info = venv.step(action)
        for k in keys:
            buf[k][t] = info[k]
        pitch[t] = info["pitch_rad"]
        rew[t] = r
        c = _step_cost(info, n)
        if c is not None:
            cost[t] = c
            has_cost = True
        done = (term | trunc) & alive
        for i in np.flatnonzero(done):
            lengths[i] = t + 1
            reasons[i] = info["termination"][i] if term[i] else "time_limit"
        alive &= ~done
        episode_start = term | trunc
        if not alive.any():
            break
    out = []
    for i, s in enumerate(seeds):
        L = int(lengths[i])
        out.append(EpisodeRecord(
            controller=name, scenario=scenario, seed=s, dt_s=env.control_dt_s,
            signals={k: buf[k][:L, i].copy() for k in keys},
            pitch_rad=pitch[:L, i].copy(), reward=rew[:L, i].copy(), termination=reasons[i] or "time_limit",
            cost=cost[:L, i].copy() if has_cost else None, actions=None if acts is None else acts[:L, i].copy(),
        ))
    return out


def _cost_metrics(cost: np.ndarray | None) -> tuple[float, float]:
    """(total cost, steps with cost > 0); NaN for both without a cost signal (or with a gap in it)."""
    if cost is None or cost.size == 0 or not np.all(np.isfinite(cost)):
        return math.nan, math.nan
    return float(np.sum(cost)), float(np.count_nonzero(cost > 0))


#: |action| at or above which an actuator command counts as at its bound
SATURATION_THRESHOLD = 0.999


def actuator_saturation_fraction(actions) -> float:
    """Fraction of the (step, corner) pairs whose actuator command is at its bound (``|a| ≥ 0.999``).

    ``actions`` (T, n_act), per corner ``[actuator, damper]``: the actuator channels are
    0, 2, …. NaN for None or an empty record.
    """
    if actions is None:
        return math.nan
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] == 0:
        return math.nan
    return float(np.mean(np.abs(a[:, 0::2]) >= SATURATION_THRESHOLD))


#: the damper command's power above this [Hz] counts as dither (the damper's own 10 Hz lag cannot follow it)
DITHER_HZ = 20.0


def damper_hf_power_share(actions, dt_s: float, above_hz: float = DITHER_HZ) -> float:
    """Share of the damper commands' power above ``above_hz`` (Welch PSD, mean removed), over the corners.

    ``actions`` (T, n_act), per corner ``[actuator, damper]``: the damper channels are 1, 3, ….
    NaN for a record too short for a spectrum or a damper command that never changes.
    """
    from scipy import signal

    if actions is None:
        return math.nan
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 64 or a.shape[1] < 2:
        return math.nan
    f, p = signal.welch(a[:, 1::2].T, fs=1.0 / dt_s, nperseg=min(256, a.shape[0]), detrend="constant", axis=-1)
    total = float(np.sum(p))
    if not math.isfinite(total) or total <= 1e-30:
        return math.nan
    return float(np.sum(p[:, f > above_hz]) / total)


def actuator_command_bias(actions) -> float:
    """|time mean| of each actuator command (action units, channels 0, 2, …), averaged over the corners."""
    if actions is None:
        return math.nan
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] == 0:
        return math.nan
    return float(np.mean(np.abs(np.mean(a[:, 0::2], axis=0))))


def power_metrics(rec: EpisodeRecord) -> dict:
    """The power and energy metrics of one episode (module docstring): a dict of
    ``mean_actuator_abs_power_W``, ``mean_actuator_signed_power_W``, ``peak_actuator_power_W``,
    ``mean_damper_power_W`` and ``actuator_energy_J_per_km``; NaN where the record lacks the
    signal (or is empty)."""
    nan = math.nan
    out = {"mean_actuator_abs_power_W": nan, "mean_actuator_signed_power_W": nan, "peak_actuator_power_W": nan,
           "mean_damper_power_W": nan, "actuator_energy_J_per_km": nan}
    sig = rec.signals

    def pod_total(key):  # (T,) sum over the corners, or None
        x = sig.get(key)
        if x is None or np.size(x) == 0:
            return None
        x = np.asarray(x, dtype=np.float64)
        return np.sum(x.reshape(x.shape[0], -1), axis=1)

    samples = sig.get("actuator_power_W")
    if samples is not None and np.size(samples) > 0:
        out["peak_actuator_power_W"] = float(np.max(np.sum(np.abs(np.asarray(samples).reshape(len(samples), -1)),
                                                           axis=1)))
    for name, key in (("mean_actuator_abs_power_W", "actuator_abs_power_mean_W"),
                      ("mean_actuator_signed_power_W", "actuator_power_mean_W"),
                      ("mean_damper_power_W", "damper_power_mean_W")):
        x = pod_total(key)
        if x is not None:
            out[name] = float(np.mean(x))
    speed = sig.get("speed_m_s")
    if speed is not None and np.size(speed) > 0 and math.isfinite(out["mean_actuator_abs_power_W"]):
        v = float(np.mean(np.asarray(speed, dtype=np.float64)))
        if v > 0:  # (Σ |P| dt) / (Σ V dt), per km
            out["actuator_energy_J_per_km"] = 1000.0 * out["mean_actuator_abs_power_W"] / v
    return out


def episode_metrics(rec: EpisodeRecord, curve: criteria.ComfortCurve | None = None,
                    band_hz: tuple[float, float] = (0.5, 20.0)) -> EpisodeMetrics:
    """All metrics of one episode (see the module docstring for the conventions)."""
    fs = 1.0 / rec.dt_s
    acc = rec.signals["body_acc_m_s2"]  # (T, n_c)
    T, n_c = acc.shape
    wk = criteria.weighted_rms(acc.T, fs, kind="wk")  # per corner
    wk_rms = float(np.sqrt(np.mean(np.square(wk))))
    wb = criteria.weighted_rms(acc.T, fs, kind="wb")
    wb_rms = float(np.sqrt(np.mean(np.square(wb))))
    ccz = criteria.continuous_comfort(acc.T, fs, kind="wb")  # (n_c, windows), each 5 s
    ccz_max = float(np.max(np.sqrt(np.mean(np.square(ccz), axis=0)))) if ccz.shape[-1] else math.nan
    total_cost, cost_steps = _cost_metrics(rec.cost)
    if T >= 16:
        psd = spectra.welch_psd(acc.T, fs)  # (n_c, F)
        mean_psd = spectra.Psd(psd.frequencies_hz, np.mean(np.atleast_2d(psd.psd), axis=0), psd.units)
        psd_g2 = spectra.to_g2_per_hz(mean_psd)
        try:
            ua = spectra.utacv_assessment(psd_g2, curve, band=band_hz)
            worst, worst_f, met = ua.worst_ratio, ua.worst_frequency_hz, ua.met_up_to_hz
        except ValueError:  # episode too short to resolve the band
            worst = worst_f = met = math.nan
        wz = criteria.sperling_wz(mean_psd.frequencies_hz, mean_psd.psd)
        f_out, p_out = psd_g2.frequencies_hz, psd_g2.psd
    else:
        worst = worst_f = met = wz = math.nan
        f_out = p_out = np.zeros(0)
    fa = rec.signals["actuator_force_N"]
    power = rec.signals["actuator_power_W"]
    return EpisodeMetrics(
        controller=rec.controller,
        scenario=rec.scenario,
        seed=rec.seed,
        rms_body_acc_m_s2=float(np.sqrt(np.mean(acc**2))),
        peak_body_acc_m_s2=float(np.max(np.abs(acc))),
        wk_rms_m_s2=wk_rms,
        wb_rms_m_s2=wb_rms,
        en12299_ccz_m_s2=ccz_max,
        iso2631_class=criteria.iso2631_comfort_class(wk_rms),
        sperling_wz=float(wz),
        utacv_worst_ratio=float(worst),
        utacv_worst_frequency_hz=float(worst_f),
        utacv_met_up_to_hz=float(met),
        max_suspension_travel_m=float(np.max(np.abs(rec.signals["suspension_travel_m"]))),
        min_air_gap_m=float(np.min(rec.signals["air_gap_m"])),
        contact=rec.termination == "contact",
        termination=rec.termination,
        rms_actuator_force_N=float(np.sqrt(np.mean(fa**2))),
        peak_actuator_force_N=float(np.max(np.abs(fa))),
        mean_actuator_power_W=float(np.mean(np.sum(np.abs(power), axis=1))),
        rms_damper_force_N=float(np.sqrt(np.mean(rec.signals["damper_force_N"] ** 2))),
        peak_pitch_deg=float(np.degrees(np.max(np.abs(rec.pitch_rad)))),
        total_reward=float(np.sum(rec.reward)),
        total_cost=total_cost,
        cost_violation_steps=cost_steps,
        episode_length_s=float(T * rec.dt_s),
        actuator_saturation_fraction=actuator_saturation_fraction(rec.actions),
        damper_hf_power_share=damper_hf_power_share(rec.actions, rec.dt_s),
        actuator_command_bias=actuator_command_bias(rec.actions),
        **power_metrics(rec),
        psd_frequencies_hz=f_out,
        psd_g2_per_hz=p_out,
    )


def evaluate(policy, env_id: str, env_kwargs: dict | None, scenarios, seeds, name: str = "policy",
             curve=None, keep_records: bool = False):
    """Metrics of ``policy`` on every scenario x seed. Returns (metrics list, records or None)."""
    metrics, records = [], []
    for sc in scenarios:
        recs = rollout(policy, env_id, env_kwargs, sc, seeds, name=name)
        metrics.extend(episode_metrics(r, curve) for r in recs)
        if keep_records:
            records.extend(recs)
    return metrics, (records if keep_records else None)


def summarize(metrics: list[EpisodeMetrics], reference: str | None = None, confidence: float = 0.95) -> dict:
    """Across-seed summary per (controller, scenario): mean, CI half width, IQM, and paired
    differences against ``reference`` on the same seeds (for the comfort metrics)."""
    groups: dict[tuple[str, str], list[EpisodeMetrics]] = {}
    for m in metrics:
        groups.setdefault((m.controller, m.scenario), []).append(m)
    out: dict = {}
    for (ctrl, sc), ms in groups.items():
        entry = {"n_seeds": len(ms), "contacts": int(sum(m.contact for m in ms)),
                 "terminations": int(sum(m.termination not in (None, "time_limit") for m in ms))}
        for k in NUMERIC_METRICS:
            vals = np.array([getattr(m, k) for m in ms], dtype=float)
            mean, half = stats.mean_ci(vals, confidence)
            entry[k] = {"mean": mean, "ci95": half, "iqm": stats.interquartile_mean(vals) if vals.size else math.nan}
        out.setdefault(ctrl, {})[sc] = entry
    if reference is not None and reference in out:
        for (ctrl, sc), ms in groups.items():
            ref = {m.seed: m for m in groups.get((reference, sc), [])}
            pairs = [(m, ref[m.seed]) for m in ms if m.seed in ref]
            if ctrl == reference or not pairs:
                continue
            diffs = {}
            for k in ("wk_rms_m_s2", "wb_rms_m_s2", "rms_body_acc_m_s2", "utacv_worst_ratio"):
                a = np.array([getattr(p[0], k) for p in pairs])
                b = np.array([getattr(p[1], k) for p in pairs])
                if np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
                    d = stats.paired_difference(a, b, confidence)
                    diffs[k] = {"mean_difference": d.mean_difference, "ci95": d.half_width,
                                "relative_difference": d.relative_difference}
            out[ctrl][sc][f"vs_{reference}"] = diffs
    return out
