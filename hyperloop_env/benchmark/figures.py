"""Benchmark report figures: matplotlib renderings of what :mod:`hyperloop_env.benchmark.report` computes.

The ``plot_*`` functions draw the evaluator's results and compute nothing that is not also
available without matplotlib: :func:`plot_headline` (Wk RMS per controller and scenario),
:func:`plot_psds` (PSD against the UTACV curve), :func:`plot_time_responses` (with the
episode-end limits), :func:`plot_seed_spread` and :func:`plot_learning_curve` (from a run's
evaluations.csv). Their pure helpers (:func:`psd_ylim`, :func:`episode_limits`,
:func:`controller_colors`, :func:`read_evaluations`) live here too. matplotlib is imported on
first use (:func:`_plt`), so importing this module needs no matplotlib. Every name is also
importable from :mod:`hyperloop_env.benchmark.report`.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass

import numpy as np

from hyperloop_env.benchmark.report import (
    ASSESSMENT_BAND_HZ,
    best_reference,
    episodes_ended_early,
    format_relative,
    mean_psds,
    relative_to_reference,
)
from hyperloop_env.envs.config import EnvConfig
from hyperloop_env.envs.limits import max_gap_m
from hyperloop_env.metrics import criteria
from hyperloop_env.model.params import QuarterParams
from hyperloop_env.utils.plotting import pyplot

DPI = 150
REFERENCE_COLOR = "0.35"  # the reference's own colour
BEHIND_COLOR = "0.7"  # the reference drawn behind another controller
LIMIT_COLOR = "tab:red"


# --------------------------------------------------------------------------- limits and axes (pure)


@dataclass(frozen=True)
class EpisodeLimits:
    """The episode-end limits the time-response figure draws [m]."""

    min_gap_m: float = 0.005
    max_gap_m: float = 0.080
    travel_limit_m: float = 0.04


def episode_limits(env_kwargs: dict | None = None) -> EpisodeLimits:
    """The limits of an env built with ``env_kwargs`` (``min_gap_m``, ``max_gap_m``, ``travel_limit_m``).

    Defaults as :class:`~hyperloop_env.envs.config.EnvConfig`; ``max_gap_m=None`` is the env's
    ``h0 + 2 ln(10)/α`` (:func:`hyperloop_env.envs.limits.max_gap_m`) of the corner in
    ``quarter`` or ``vehicle`` (when given as parameter objects), else of the default corner.
    """

    kw = dict(env_kwargs or {})
    corner = kw.get("quarter")
    if not isinstance(corner, QuarterParams):
        corner = getattr(kw.get("vehicle"), "corner_params", None)
    if not isinstance(corner, QuarterParams):
        corner = QuarterParams()
    gmax = kw.get("max_gap_m")
    return EpisodeLimits(
        min_gap_m=float(kw.get("min_gap_m", EnvConfig.min_gap_m)),
        max_gap_m=float(gmax) if gmax is not None else max_gap_m(corner),
        travel_limit_m=float(kw.get("travel_limit_m", EnvConfig.travel_limit_m)),
    )


def _decade_below(v: float) -> float:
    return 10.0 ** math.floor(math.log10(v))


def psd_ylim(psd_max: float, curve_min: float, curve_max: float, psd_min: float = 0.0, peak_min: float = math.nan,
             decades_below_psd: float = 4.0, below_curve: float = 1e-3, max_decades: float = 9.0
             ) -> tuple[float, float]:
    """Y range [g²/Hz] of a PSD figure, on whole decades.

    Top: the decade above twice the larger of the largest PSD and the curve's largest value.
    Bottom: the lowest of ``below_curve`` x the curve's minimum, ``decades_below_psd``
    decades under the largest PSD and two decades under ``peak_min`` (the smallest of the
    controllers' peaks, so that each controller's PSD shows); raised to the decade under
    ``psd_min`` (the data's low end, e.g. a low percentile) where the data stay above it,
    but always a decade under the curve's minimum, and never more than ``max_decades``
    under the top: a PSD that falls to 1e-23 does not stretch the axis.
    """
    ok = lambda v: math.isfinite(v) and v > 0  # noqa: E731
    vals = [v for v in (psd_max, curve_max) if ok(v)]
    hi = 10.0 ** math.ceil(math.log10(2.0 * max(vals))) if vals else 1.0
    cands = [v for v in (below_curve * curve_min, psd_max * 10.0 ** -decades_below_psd, 1e-2 * peak_min) if ok(v)]
    lo = _decade_below(min(cands)) if cands else hi * 10.0 ** -max_decades
    if ok(psd_min):
        lo = max(lo, _decade_below(psd_min))
    if ok(curve_min):
        lo = min(lo, _decade_below(curve_min / 2.0))
    return max(lo, hi * 10.0 ** -max_decades), hi


def _span_with_limits(lo: float, hi: float, limits, reach: float = 3.0) -> tuple[list[float], list[float]]:
    """(limits to draw inside the axes, limits off scale): a limit is drawn when it lies within
    ``reach`` data spans of the data, so a 1 mm response is not flattened by a 40 mm limit."""
    span = max(hi - lo, 1e-12)
    inside, outside = [], []
    for v in limits:
        (inside if (lo - reach * span) <= v <= (hi + reach * span) else outside).append(v)
    return inside, outside


def controller_colors(controllers, reference: str | None = None) -> dict[str, str]:
    """A colour per controller, the same in every figure: grey for the reference, tab10 for the others."""
    palette = [f"C{i}" for i in range(10) if i != 7]  # C7 is tab10's grey
    out, i = {}, 0
    for c in controllers:
        if c == reference:
            out[c] = REFERENCE_COLOR
        else:
            out[c] = palette[i % len(palette)]
            i += 1
    return out


# --------------------------------------------------------------------------- figures


_RC = {"font.size": 8.5, "axes.titlesize": 9, "axes.labelsize": 8.5, "legend.fontsize": 8, "xtick.labelsize": 8,
       "ytick.labelsize": 8, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
       "axes.spines.right": False}


def _save(fig, path):
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    pyplot().close(fig)


def _grid(n: int, ncols: int):
    ncols = max(1, min(ncols, n))
    return math.ceil(n / ncols), ncols


def _hide_unused(axes, n: int, xlabel: str | None = None):
    """Hide the empty cells of a grid of shared-x axes; the panel above each shows its x labels."""
    nrows, ncols = axes.shape
    for k in range(n, nrows * ncols):
        r, c = divmod(k, ncols)
        axes[r][c].set_visible(False)
        if r > 0:
            axes[r - 1][c].xaxis.set_tick_params(labelbottom=True)
            if xlabel:
                axes[r - 1][c].set_xlabel(xlabel)


def plot_headline(summary: dict, meta: dict, path, reference: str | None = None):
    """Wk RMS (mean ± 95 % CI) per controller, one panel per scenario; the best bar outlined.

    Each bar is annotated with its paired difference to the reference (or its ratio to the
    best); hatched bars ended some episodes early. A panel's axis turns logarithmic when
    its values differ by more than 30x.
    """
    plt = pyplot()
    ctrls, scenarios = meta["controllers"], meta["scenarios"]
    colors = controller_colors(ctrls, reference)
    nrows, ncols = _grid(len(scenarios), 3)
    with plt.rc_context(_RC):
        fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 0.42 * len(ctrls) * nrows + 1.0 * nrows + 0.3),
                                 squeeze=False, sharey=True)
        y = np.arange(len(ctrls))
        for k, sc in enumerate(scenarios):
            ax = axes.flat[k]
            best = best_reference(summary, ctrls, sc)
            means, halves, notes = [], [], []
            for c in ctrls:
                e = summary.get(c, {}).get(sc)
                if e is None:
                    means.append(math.nan)
                    halves.append(0.0)
                    notes.append("")
                    continue
                m, h = e["wk_rms_m_s2"]["mean"], e["wk_rms_m_s2"]["ci95"]
                means.append(m)
                halves.append(h if h is not None and math.isfinite(h) else 0.0)
                if reference is not None and c == reference:
                    note = "reference"
                elif reference is not None:
                    note = format_relative(relative_to_reference(summary, c, sc, reference))
                else:
                    note = f"{m / best[1]:.2f}× best" if best and best[1] > 0 and math.isfinite(m) else ""
                if episodes_ended_early(e):
                    note += f", ended early {episodes_ended_early(e)}/{e['n_seeds']}"
                notes.append(note)
            means_a, halves_a = np.array(means, float), np.array(halves, float)
            finite = means_a[np.isfinite(means_a) & (means_a > 0)]
            log = finite.size > 1 and finite.max() / finite.min() > 30
            for j, c in enumerate(ctrls):
                if not math.isfinite(means[j]):
                    continue
                e = summary[c][sc]
                ax.barh(j, means[j], xerr=halves[j], color=colors[c], height=0.65,
                        hatch="///" if episodes_ended_early(e) else None, edgecolor="k" if best and best[0] == c else "none",
                        linewidth=1.4, error_kw={"elinewidth": 1, "capsize": 2.5, "ecolor": "k"})
            right = np.nanmax(means_a + halves_a) if finite.size else 1.0
            for j, note in enumerate(notes):
                if note and math.isfinite(means[j]):
                    ax.annotate(note, xy=(means[j] + halves[j], j), xytext=(3, 0), textcoords="offset points",
                                va="center", fontsize=7)
            if log:
                ax.set_xscale("log")
                ax.set_xlim(finite.min() / 2, right * 30)
            else:
                ax.set_xlim(0, right * 1.6)
            ax.set_title(sc)
            ax.set_xlabel("Wk RMS body acc. [m/s²]")
            ax.grid(True, axis="x", which="both")
            ax.grid(False, axis="y")
        axes[0][0].set_yticks(y)
        axes[0][0].set_yticklabels(ctrls)
        axes[0][0].invert_yaxis()
        for ax in axes.flat[len(scenarios):]:
            ax.set_visible(False)
        vs = f"paired difference to {reference}" if reference else "ratio to the best"
        n_seeds = int(meta.get("seeds_per_scenario") or len(meta["seeds"]))
        any_early = any(episodes_ended_early(e) for c in ctrls for e in summary.get(c, {}).values())
        fig.suptitle(f"Wk-weighted RMS body acceleration (ISO 2631-1), mean ± 95 % CI over {n_seeds} "
                     f"seed{'s' if n_seeds != 1 else ''}\nlabels: {vs}; outlined: the lowest with no episode "
                     "ended early" + ("; hatched: some episodes ended early" if any_early else ""), fontsize=8.5)
        fig.tight_layout(rect=(0, 0, 1, max(0.8, 1 - 0.55 / fig.get_figheight())))  # room for the two-line title
        _save(fig, path)


def plot_psds(metrics, scenario, path, curve=None, reference: str | None = "passive", controllers=None,
              band_hz=ASSESSMENT_BAND_HZ):
    """Mean (over seeds) body-acceleration PSD of each controller against the UTACV curve.

    One panel per controller (shared axes), the reference drawn thin and grey behind
    the others; the criterion's band unshaded, the rest of the axis shaded.
    """
    plt = pyplot()
    curve = curve or criteria.utacv_curve()
    psds = mean_psds(metrics, scenario)
    ctrls = [c for c in (controllers or list(dict.fromkeys(m.controller for m in metrics))) if c in psds]
    ref = reference if reference in psds else None
    colors = controller_colors(ctrls, ref)
    cf, cp = np.asarray(curve.frequencies_hz), np.asarray(curve.psd_limit_g2_per_hz)
    f_all = np.concatenate([f for f, _ in psds.values()]) if psds else cf
    x_lo, x_hi = max(float(cf[0]), float(f_all.min())), min(float(cf[-1]), float(f_all.max()))
    if not x_lo < x_hi:
        x_lo, x_hi = float(cf[0]), float(cf[-1])
    in_view = (cf >= x_lo) & (cf <= x_hi)
    in_band = (cf >= band_hz[0]) & (cf <= band_hz[1])
    shown = np.concatenate([p[(f >= x_lo) & (f <= x_hi)] for f, p in psds.values()] + [np.zeros(0)])
    shown = shown[np.isfinite(shown) & (shown > 0)]
    y_lo, y_hi = psd_ylim(float(shown.max()) if shown.size else 0.0,
                          float(np.min(cp[in_band] if in_band.any() else cp)),
                          float(np.max(cp[in_view] if in_view.any() else cp)),
                          psd_min=float(np.percentile(shown, 1)) if shown.size else 0.0,
                          peak_min=min((float(np.max(p[(f >= x_lo) & (f <= x_hi)], initial=0.0))
                                        for f, p in psds.values()), default=math.nan))
    n = max(len(ctrls), 1)
    nrows, ncols = _grid(n, 2 if n <= 4 else 3)
    with plt.rc_context(_RC):
        fig, axes = plt.subplots(nrows, ncols, figsize=(3.6 * ncols, 2.6 * nrows + 0.6), squeeze=False,
                                 sharex=True, sharey=True)
        handles = {}
        for k, ctrl in enumerate(ctrls):
            ax = axes.flat[k]
            for a, b in ((x_lo, band_hz[0]), (band_hz[1], x_hi)):
                if a < b:
                    handles["outside"] = ax.axvspan(a, b, color="0.93", lw=0, zorder=0)
            handles["curve"], = ax.loglog(cf, cp, "k--", lw=1.5, zorder=3)
            if ref is not None and ctrl != ref:
                handles["ref"], = ax.loglog(*psds[ref], color=BEHIND_COLOR, lw=0.8, zorder=1)
            line, = ax.loglog(*psds[ctrl], color=colors[ctrl], lw=1.1, zorder=2)
            if ctrl != ref:
                handles["ctrl"] = line
            ax.set_title(ctrl + (" (reference)" if ctrl == ref else ""))
            ax.grid(True, which="major", alpha=0.3)
            ax.set_xlim(x_lo, x_hi)
            ax.set_ylim(y_lo, y_hi)
        for r in range(nrows):
            axes[r][0].set_ylabel("body acc. PSD [g²/Hz]")
        for c in range(ncols):
            axes[-1][c].set_xlabel("frequency [Hz]")
        _hide_unused(axes, n, "frequency [Hz]")
        labels = {"ctrl": "controller (panel title)", "ref": f"{ref} (reference)", "curve": f"{curve.name} limit",
                  "outside": f"outside the criterion's band ({band_hz[0]:g}–{band_hz[1]:g} Hz)"}
        keys = [k for k in ("ctrl", "ref", "curve", "outside") if k in handles]
        seeds = len({m.seed for m in metrics if m.scenario == scenario})
        fig.suptitle(f"Body acceleration PSD, mean over {seeds} seed{'s' if seeds != 1 else ''}, "
                     f"against the UTACV criterion — {scenario}")
        fig.tight_layout(rect=(0, 0.06 if nrows > 1 else 0.1, 1, 1))
        fig.legend([handles[k] for k in keys], [labels[k] for k in keys], loc="lower center", ncol=len(keys),
                   frameon=False, bbox_to_anchor=(0.5, 0.0))
        _save(fig, path)


def plot_time_responses(records, scenario, path, limits: EpisodeLimits | None = None,
                        reference: str | None = "passive", controllers=None):
    """Body acceleration, suspension travel and air gap (front corner) of the first seed.

    One row per controller, shared axes, the reference's response thin and grey behind
    each; the episode-end limits (``limits``, default :func:`episode_limits` ``()``) as red
    dashed lines where they fall near the data, else named as off scale.
    """
    plt = pyplot()
    limits = limits or episode_limits()
    first: dict[str, object] = {}
    for r in records:
        if r.scenario == scenario and r.controller not in first:
            first[r.controller] = r
    ctrls = [c for c in (controllers or list(first)) if c in first]
    if not ctrls:
        return
    seed = first[ctrls[0]].seed
    ref_rec = next((r for r in records if r.scenario == scenario and r.controller == reference and r.seed == seed),
                   None)
    colors = controller_colors(ctrls, reference if ref_rec is not None else None)
    cols = (("body_acc_m_s2", 1.0, "Body acceleration [m/s²]", ()),
            ("suspension_travel_m", 1e3, "Suspension travel [mm]",
             (-1e3 * limits.travel_limit_m, 1e3 * limits.travel_limit_m)),
            ("air_gap_m", 1e3, "Air gap [mm]", (1e3 * limits.min_gap_m, 1e3 * limits.max_gap_m)))
    n = len(ctrls)
    t_max = max(float(first[c].time_s[-1]) for c in ctrls if first[c].length)
    with plt.rc_context(_RC):
        fig, axes = plt.subplots(n, 3, figsize=(10.5, 1.25 * n + 1.1), squeeze=False, sharex=True, sharey="col")
        for i, ctrl in enumerate(ctrls):
            r = first[ctrl]
            for j, (key, scale, _, _) in enumerate(cols):
                ax = axes[i][j]
                if ref_rec is not None and ctrl != reference:
                    ax.plot(ref_rec.time_s, scale * ref_rec.signals[key][:, 0], color=BEHIND_COLOR, lw=0.6)
                ax.plot(r.time_s, scale * r.signals[key][:, 0], color=colors[ctrl], lw=0.8)
                if r.termination not in (None, "time_limit"):
                    ax.axvline(r.time_s[-1], color=LIMIT_COLOR, lw=0.8, ls=":")
                    if j == 0:  # inside the axes, on the side of the end line with more room
                        right = r.time_s[-1] > 0.6 * t_max
                        ax.annotate(f"ended: {r.termination}", xy=(r.time_s[-1], 1), xycoords=("data", "axes fraction"),
                                    xytext=(-3 if right else 3, -3), textcoords="offset points",
                                    ha="right" if right else "left", va="top", fontsize=7, color=LIMIT_COLOR,
                                    bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1})
            axes[i][0].set_ylabel(ctrl + (" (ref.)" if ctrl == reference else ""), fontweight="bold")
        for j, (key, scale, title, lims) in enumerate(cols):
            axes[0][j].set_title(title)
            axes[-1][j].set_xlabel("time [s]")
            if not lims:
                continue
            recs = [first[c] for c in ctrls] + ([ref_rec] if ref_rec is not None else [])
            lo = min(float(np.min(scale * x.signals[key][:, 0])) for x in recs)
            hi = max(float(np.max(scale * x.signals[key][:, 0])) for x in recs)
            inside, outside = _span_with_limits(lo, hi, lims)
            for i in range(n):
                for v in inside:
                    axes[i][j].axhline(v, color=LIMIT_COLOR, lw=0.9, ls="--")
            notes = []
            if inside:
                notes.append(f"limit{'s' if len(inside) > 1 else ''} {_mm_list(inside)} mm (red dashed)")
            if outside:
                notes.append(f"limit{'s' if len(outside) > 1 else ''} {_mm_list(outside)} mm off scale")
            axes[0][j].set_title(title + "\n" + "; ".join(notes), fontsize=8.5)
            pad = 0.05 * (max([hi] + inside) - min([lo] + inside))
            axes[0][j].set_ylim(min([lo] + inside) - pad, max([hi] + inside) + pad)
        behind = f"; grey: {reference} on the same seed" if ref_rec is not None else ""
        fig.suptitle(f"Time response, front corner, seed {seed} — {scenario}{behind}", fontsize=9)
        fig.tight_layout()
        _save(fig, path)


def _mm_list(values) -> str:
    """[-40, 40] -> "±40"; [5, 79.976] -> "5 and 80"."""
    vals = sorted(values)
    if len(vals) == 2 and math.isclose(vals[0], -vals[1]):
        return f"±{vals[1]:.3g}"
    return " and ".join(f"{v:.3g}" for v in vals)


def plot_seed_spread(metrics, path, key="wk_rms_m_s2", label="Wk RMS body acc. [m/s²]",
                     reference: str | None = "passive", controllers=None):
    """Per-seed values of ``key`` for each controller, one panel per scenario (bar: the mean; x: ended early)."""
    plt = pyplot()
    scenarios = list(dict.fromkeys(m.scenario for m in metrics))
    ctrls = list(controllers or dict.fromkeys(m.controller for m in metrics))
    colors = controller_colors(ctrls, reference if reference in ctrls else None)
    nrows, ncols = _grid(len(scenarios), 4)
    with plt.rc_context(_RC):
        fig, axes = plt.subplots(nrows, ncols, figsize=(2.9 * ncols, 3.0 * nrows + 0.4), squeeze=False)
        for ax, sc in zip(axes.flat, scenarios):
            for j, c in enumerate(ctrls):
                ms = [m for m in metrics if m.scenario == sc and m.controller == c]
                if not ms:
                    continue
                vals = np.array([getattr(m, key) for m in ms], float)
                early = np.array([m.termination not in (None, "time_limit") for m in ms])
                x = np.full(len(vals), j) + np.linspace(-0.18, 0.18, len(vals))
                ax.scatter(x[~early], vals[~early], s=14, color=colors[c], zorder=2)
                if early.any():
                    ax.scatter(x[early], vals[early], s=22, marker="x", color=LIMIT_COLOR, zorder=2)
                ax.hlines(np.nanmean(vals), j - 0.3, j + 0.3, color="k", lw=1, zorder=3)
            ax.set_xticks(range(len(ctrls)))
            ax.set_xticklabels(ctrls, rotation=45, ha="right")
            ax.set_title(sc)
            ax.grid(True, axis="y")
            ax.grid(False, axis="x")
            ax.set_xlim(-0.6, len(ctrls) - 0.4)
        for r in range(nrows):
            axes[r][0].set_ylabel(label)
        for ax in axes.flat[len(scenarios):]:
            ax.set_visible(False)
        any_early = any(m.termination not in (None, "time_limit") for m in metrics)
        fig.suptitle("Per-seed values (dots" + ("; red x: the episode ended early" if any_early else "")
                     + ") and their mean (bar)")
        fig.tight_layout()
        _save(fig, path)


# --------------------------------------------------------------------------- learning curve

EVALUATION_COLUMNS = ("num_timesteps", "wk_rms_m_s2", "contacts", "mean_reward")


def read_evaluations(path) -> dict[str, np.ndarray]:
    """The in-training evaluations of a run's ``evaluations.csv`` (agents/train), sorted by step.

    Returns arrays ``num_timesteps``, ``wk_rms_m_s2``, ``contacts``, ``mean_reward``; a step
    evaluated twice (a resumed run) keeps its last row, rows that do not parse are
    skipped. ValueError when the file holds no evaluation.
    """
    by_step: dict[int, tuple[float, float, float]] = {}
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            try:
                by_step[int(float(row["num_timesteps"]))] = tuple(float(row[k]) for k in EVALUATION_COLUMNS[1:])
            except (KeyError, TypeError, ValueError):
                continue
    if not by_step:
        raise ValueError(f"{path}: no evaluation rows (columns {', '.join(EVALUATION_COLUMNS)})")
    steps = sorted(by_step)
    vals = np.array([by_step[s] for s in steps], float)
    return {"num_timesteps": np.array(steps), "wk_rms_m_s2": vals[:, 0], "contacts": vals[:, 1],
            "mean_reward": vals[:, 2]}


def plot_learning_curve(evaluations_csv_path, out_png_path, baselines: dict[str, float] | None = None):
    """Wk RMS (top) and mean episode reward (bottom) of the in-training evaluations against steps.

    ``baselines``: {name: Wk RMS [m/s²]} drawn as horizontal lines, labelled at the right
    edge outside the axes. Evaluations in which an episode ended by contact are marked.
    """
    from matplotlib.ticker import EngFormatter

    plt = pyplot()
    ev = read_evaluations(evaluations_csv_path)
    x = ev["num_timesteps"]
    contact = ev["contacts"] > 0
    baselines = {k: float(v) for k, v in (baselines or {}).items() if v is not None and math.isfinite(float(v))}
    colors = controller_colors(list(baselines), None)
    with plt.rc_context(_RC):
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6.5, 5.0), sharex=True, height_ratios=(3, 2))
        ax1.plot(x, ev["wk_rms_m_s2"], "-o", color="k", ms=3, lw=1.2, label="trained policy")
        if contact.any():
            ax1.plot(x[contact], ev["wk_rms_m_s2"][contact], "x", color=LIMIT_COLOR, ms=7, mew=1.5,
                     label="evaluation with contacts")
        for name, v in baselines.items():
            ax1.axhline(v, color=colors[name], lw=1, ls="--")
            ax1.annotate(name, xy=(1, v), xycoords=("axes fraction", "data"), xytext=(4, 0),
                         textcoords="offset points", va="center", fontsize=7.5, color=colors[name])
        vals = np.concatenate([ev["wk_rms_m_s2"], list(baselines.values())])
        vals = vals[np.isfinite(vals) & (vals > 0)]
        if vals.size and vals.max() / vals.min() > 10:
            ax1.set_yscale("log")
        ax1.set_ylabel("Wk RMS body acc. [m/s²]")
        ax1.set_title("In-training evaluations" + (" (dashed: baselines)" if baselines else ""))
        ax1.legend(loc="best", frameon=False)
        ax2.plot(x, ev["mean_reward"], "-o", color="k", ms=3, lw=1.2)
        if contact.any():
            ax2.plot(x[contact], ev["mean_reward"][contact], "x", color=LIMIT_COLOR, ms=7, mew=1.5)
        ax2.set_ylabel("mean episode reward")
        ax2.set_xlabel("environment steps")
        ax2.xaxis.set_major_formatter(EngFormatter(sep=""))
        fig.tight_layout()
        _save(fig, out_png_path)
