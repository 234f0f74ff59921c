"""The benchmark report (hyperloop_env.benchmark.report): rounding, the finding, the tables, the figures' axes."""

import inspect
import math

import numpy as np
import pytest

import hyperloop_env
from hyperloop_env.metrics import evaluation
from hyperloop_env.benchmark import report
from hyperloop_env.metrics import criteria
from hyperloop_env.benchmark import writer
from hyperloop_env.benchmark import figures
from hyperloop_env.metrics.evaluation import EpisodeMetrics

SHORT = {"episode_s": 2.0, "max_episode_steps": 400}
#: a raised minimum gap: on roughness the first seed's episodes end by contact, the second's run to the end
RAISED_GAP = dict(SHORT, min_gap_m=0.026)


# --------------------------------------------------------------------------- format_ci


@pytest.mark.parametrize("mean, half, text", [
    (0.123, 1.9e-17, "0.123"),  # identical seeds: no "± 0", no 1.9e-17
    (0.0482, 0.0, "0.0482"),
    (2.1234, 0.334, "2.12 ± 0.33"),
    (692.3, 230.1, "690 ± 230"),
    (0.0273, 0.00077, "0.02730 ± 0.00077"),
    (-0.0523, 0.0041, "-0.0523 ± 0.0041"),
    (0.0996, 0.00996, "0.100 ± 0.010"),  # the CI rounds up to 0.010: two digits of it, not three
    (10.0, 0.67, "10.00 ± 0.67"),
    (0.0, 0.0, "0"),
    (0.0, 0.0012, "0.0000 ± 0.0012"),
    (-0.00001, 0.02, "0.000 ± 0.020"),  # no "-0.000"
    (5.0, math.nan, "5.00"),  # one seed: no CI
    (math.nan, 0.1, "n/a"),
    (math.inf, 0.1, "n/a"),
    (None, None, "n/a"),
    (1.23e-7, 4.5e-9, "(1.230 ± 0.045)e-7"),
    (1.234e6, 2.1e4, "(1.234 ± 0.021)e6"),
    (3e-5, 2e-4, "(0.3 ± 2.0)e-4"),
    (1e-20, 0.0, "1.00e-20"),
    (-4.56e8, math.nan, "-4.56e8"),
    (12345.0, 0.0, "12300"),
    (0.09996, 0.0, "0.100"),
])
def test_format_ci(mean, half, text):
    assert report.format_ci(mean, half) == text


def test_format_ci_signed_and_the_negligible_threshold():
    assert report.format_ci(-45.23, 3.1, signed=True) == "-45.2 ± 3.1"
    assert report.format_ci(12.0, 3.1, signed=True) == "+12.0 ± 3.1"
    assert report.format_ci(0.0, 0.5, signed=True) == "0.00 ± 0.50"
    # a real, if small, spread keeps its "±"; rounding noise does not
    assert "±" in report.format_ci(1.0, 1e-5)
    assert "±" not in report.format_ci(1.0, 0.5 * report.NEGLIGIBLE_CI)
    assert report.format_relative((-0.4523, 0.031)) == "-45.2 ± 3.1 %"
    assert report.format_relative((-0.75, 0.0)) == "-75.0 %"
    assert report.format_relative(None) == "—"


# --------------------------------------------------------------------------- the finding (pure)


def _metrics(ctrl, sc, seed, wk, termination="time_limit", utacv=0.5, sat=0.0, psd=None):
    f, p = psd if psd is not None else (np.zeros(0), np.zeros(0))
    nan = math.nan
    return EpisodeMetrics(
        controller=ctrl, scenario=sc, seed=seed, rms_body_acc_m_s2=1.2 * wk, peak_body_acc_m_s2=5 * wk,
        wk_rms_m_s2=wk, wb_rms_m_s2=0.9 * wk, en12299_ccz_m_s2=0.9 * wk, iso2631_class="", sperling_wz=2.0,
        utacv_worst_ratio=utacv, utacv_worst_frequency_hz=4.0, utacv_met_up_to_hz=20.0,
        max_suspension_travel_m=0.01, min_air_gap_m=0.03, contact=termination == "contact",
        termination=termination, rms_actuator_force_N=0.0, peak_actuator_force_N=0.0, mean_actuator_power_W=0.0,
        rms_damper_force_N=0.0, peak_pitch_deg=0.1, total_reward=-1.0, total_cost=nan, cost_violation_steps=nan,
        episode_length_s=2.0, actuator_saturation_fraction=sat, psd_frequencies_hz=f, psd_g2_per_hz=p)


def _psd(level_low, level_high):
    f = np.arange(0.25, 100.0, 0.25)
    return f, np.where(f < 20.0, level_low, level_high)


def _case():
    """passive (reference), good (best: 40 % lower), early (lower still but 2 of 3 episodes end by contact),
    loud (above UTACV, saturated, 1000x the power above 20 Hz); 'flat' is deterministic (identical seeds)."""
    ms = []
    for i, seed in enumerate((1, 2, 3)):
        ms.append(_metrics("passive", "rough", seed, 2.0 + 0.1 * i, utacv=3.0, psd=_psd(1e-3, 1e-6)))
        ms.append(_metrics("good", "rough", seed, 1.2 + 0.1 * i + 0.01 * i * i, psd=_psd(1e-4, 1e-6)))
        ms.append(_metrics("early", "rough", seed, 0.5, termination="contact" if i < 2 else "time_limit",
                           psd=_psd(1e-4, 1e-6)))
        ms.append(_metrics("loud", "rough", seed, 1.9 + 0.1 * i, utacv=1.6, sat=0.4, psd=_psd(1e-4, 1e-3)))
        for c, wk in (("passive", 0.123), ("good", 0.05), ("early", 0.06), ("loud", 0.07)):
            ms.append(_metrics(c, "flat", seed, wk, psd=_psd(1e-5, 1e-8)))
    summary = evaluation.summarize(ms, reference="passive")
    meta = {"env_id": "fake", "controllers": ["passive", "good", "early", "loud"], "scenarios": ["rough", "flat"],
            "seeds": [1, 2, 3], "env_kwargs": {}, "observations": {}}
    return ms, summary, meta


def test_finding_names_the_best_its_difference_and_the_exceptions():
    ms, summary, meta = _case()
    f = report.compute_finding(summary, meta, "passive", ms)
    rough, flat = f.scenarios
    assert rough.best == "good" and flat.best == "good"
    assert rough.lower_but_ended_early == ("early",)  # lower, but not eligible
    rel, half = rough.relative
    d = summary["good"]["rough"]["vs_passive"]["wk_rms_m_s2"]
    assert rel == pytest.approx(d["relative_difference"]) and rel < -0.3
    assert half == pytest.approx(d["ci95"] / summary["passive"]["rough"]["wk_rms_m_s2"]["mean"])
    assert f.ended_early == (("early", "rough", 2, 3, "contact"),)
    assert {(c, sc) for c, sc, *_ in f.utacv_exceeded} == {("passive", "rough"), ("loud", "rough")}
    assert [(c, sc) for c, sc, _ in f.saturated] == [("loud", "rough")]
    hf = {(c, sc): r for c, sc, r, _ in f.high_frequency}
    assert set(hf) == {("loud", "rough")} and hf["loud", "rough"] == pytest.approx(1000.0)

    text = "\n".join(report.finding_lines(f))
    assert "**rough**: `good` has the lowest Wk-weighted RMS body acceleration" in text
    assert "lower than `passive`'s" in text and "`early` lower, but over episodes that ended early" in text
    assert "Episodes ended early in rough: `early` (2/3: contact)" in text
    assert "`loud` 40 %" in text and "1,000× `passive`" in text
    # the deterministic scenario: 3 significant digits, no "± 0"
    assert "`good` has the lowest Wk-weighted RMS body acceleration, 0.0500 m/s², 59.3 % lower than " \
           "`passive`'s 0.123 m/s²" in text


def test_finding_without_reference_and_without_a_complete_controller():
    ms, summary, meta = _case()
    plain = evaluation.summarize(ms)
    f = report.compute_finding(plain, meta, None)
    assert f.scenarios[0].best == "good" and f.scenarios[0].relative is None
    assert f.high_frequency == ()  # no metrics given: no PSD note
    meta1 = dict(meta, controllers=["early"])
    f1 = report.compute_finding(plain, meta1, None)
    assert f1.scenarios[0].best is None
    assert "no controller ran every episode to the end" in report.finding_lines(f1)[0]
    meets = report.compute_finding(plain, dict(meta, controllers=["good"]), None)
    assert any("Every controller meets the UTACV criterion" in line for line in report.finding_lines(meets))


def test_high_frequency_ratio_and_band_power():
    f, p = _psd(1.0, 2.0)
    assert report.band_power(f, p, 20.0) == pytest.approx(2.0 * 80.0)  # 2 g²/Hz over 20-100 Hz
    assert report.band_power(f, p, 0.0, 20.0) == pytest.approx(1.0 * (20.0 - 0.25))
    ms = [_metrics("a", "s", 1, 1.0, psd=_psd(1e-4, 1e-6)), _metrics("b", "s", 1, 1.0, psd=_psd(1e-4, 1e-6)),
          _metrics("c", "s", 1, 1.0, psd=_psd(1e-4, 1e-3))]
    r = report.high_frequency_ratios(ms, "s", None)  # against the median of the others
    assert r["c"][0] == pytest.approx(1000.0) and r["a"][0] < 1.0
    assert report.high_frequency_ratios(ms, "s", "a")["c"] == (pytest.approx(1000.0), "a")


def test_assessment_band_is_the_evaluators():
    default = inspect.signature(evaluation.episode_metrics).parameters["band_hz"].default
    assert tuple(default) == report.ASSESSMENT_BAND_HZ


# --------------------------------------------------------------------------- tables and report.md


def test_compact_table_and_report_layout(tmp_path):
    ms, summary, meta = _case()
    lines = report.summary_table_lines(summary, meta, "passive")
    assert lines[0].count("|") == 7  # six columns
    assert lines[0] == ("| scenario | controller | Wk RMS [m/s²] | Wk vs passive (paired) | ended early "
                        "| F_a at bound [%] |")
    good_flat = next(line for line in lines if line.startswith("| flat | **good** |"))
    assert "**0.0500**" in good_flat and "-59.3 %" in good_flat and "±" not in good_flat
    assert "| rough | early | 0.500 | " in "\n".join(lines) and "2/3" in "\n".join(lines)

    path = tmp_path / "report.md"
    report.write_markdown(path, summary, meta, {"headline": "figures/headline_wk.png",
                                                "rough": {"PSD vs UTACV": "figures/psd_rough.png"}}, "passive", ms)
    text = path.read_text()
    order = [text.index(s) for s in ("## Finding", "![Wk RMS per controller and scenario](figures/headline_wk.png)",
                                     "| scenario | controller |", "## Details per scenario", "### rough",
                                     "| controller | observes |", "![PSD vs UTACV](figures/psd_rough.png)",
                                     "## Definitions")]
    assert order == sorted(order)
    assert "Wb RMS [m/s²]" in text and "Δ Wb vs passive" in text and "total cost" in text
    # deterministic seeds: never a "± 0" or a 1e-17 CI
    assert "± 0 " not in text and "± 0 |" not in text and "e-17" not in text and "e-18" not in text


# --------------------------------------------------------------------------- axes and limits (pure)


def test_psd_ylim_stays_in_the_meaningful_range():
    lo, hi = figures.psd_ylim(psd_max=2.6e-2, curve_min=2e-5, curve_max=8e-4)
    assert hi == pytest.approx(1e-1) and lo == pytest.approx(1e-8)
    # a PSD that falls to 1e-23 does not pull the axis down
    lo, hi = figures.psd_ylim(psd_max=2.6e-2, curve_min=2e-5, curve_max=8e-4, psd_min=1e-23)
    assert lo == pytest.approx(1e-8)
    # the data's low end raises the bottom, but the curve's minimum stays in view
    lo, _ = figures.psd_ylim(psd_max=2.6e-2, curve_min=2e-5, curve_max=8e-4, psd_min=2e-6)
    assert lo == pytest.approx(1e-6)
    lo, _ = figures.psd_ylim(psd_max=2.6e-2, curve_min=2e-5, curve_max=8e-4, psd_min=1e-3)
    assert lo <= 1e-5
    # a quiet controller's peak (4e-8) still shows two decades under it
    lo, hi = figures.psd_ylim(psd_max=6e-4, curve_min=2e-5, curve_max=8e-4, peak_min=4e-8)
    assert lo == pytest.approx(1e-10) and hi == pytest.approx(1e-2)
    lo, hi = figures.psd_ylim(psd_max=1.0, curve_min=1e-30, curve_max=1.0, peak_min=1e-30)
    assert lo == pytest.approx(hi * 1e-9)  # never more than 9 decades


def test_episode_limits_follow_the_env_arguments():
    import gymnasium as gym

    d = figures.episode_limits()
    env = gym.make(hyperloop_env.POD_ID)
    try:
        assert d.max_gap_m == pytest.approx(env.unwrapped.core.max_gap_m) and d.max_gap_m == pytest.approx(0.080,
                                                                                                          abs=1e-3)
    finally:
        env.close()
    assert (d.min_gap_m, d.travel_limit_m) == (0.005, 0.04)
    custom = figures.episode_limits({"min_gap_m": 0.01, "travel_limit_m": 0.03, "max_gap_m": 0.07})
    assert (custom.min_gap_m, custom.travel_limit_m, custom.max_gap_m) == (0.01, 0.03, 0.07)
    assert figures.episode_limits({"max_gap_m": None}).max_gap_m == pytest.approx(d.max_gap_m)


# --------------------------------------------------------------------------- figures


@pytest.fixture
def captured(monkeypatch):
    """The figures the plot functions would save, kept open for inspection."""
    figs = []

    def save(fig, path):
        figs.append(fig)
        fig.savefig(path, dpi=figures.DPI)

    monkeypatch.setattr(figures, "_save", save)  # the plot functions live in figures
    yield figs
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def _hlines(ax):
    return sorted(round(float(line.get_ydata()[0]), 6) for line in ax.get_lines()
                  if len(set(np.asarray(line.get_ydata(), float))) == 1 and len(line.get_ydata()) == 2)


@pytest.fixture(scope="module")
def rollout_case():
    class Bang:  # actuator at its bound: saturated, and quickly at a limit
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.tile(np.array([1.0, 0.0, 1.0, 0.0], np.float32), (np.atleast_2d(obs).shape[0], 1)), state

    class Zero:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((np.atleast_2d(obs).shape[0], 4), np.float32), state

    metrics, records = [], []
    for name, pol in (("zero", Zero()), ("bang", Bang())):
        ms, recs = evaluation.evaluate(pol, hyperloop_env.POD_ID, RAISED_GAP, ["step_1mm", "roughness"],
                                       [1_000_000, 1_000_001], name=name, keep_records=True)
        metrics += ms
        records += recs
    summary = evaluation.summarize(metrics, reference="zero")
    meta = {"env_id": hyperloop_env.POD_ID, "env_kwargs": RAISED_GAP, "controllers": ["zero", "bang"],
            "scenarios": ["step_1mm", "roughness"], "seeds": [1_000_000, 1_000_001], "reference": "zero",
            "observations": {}}
    return {"meta": meta, "summary": summary}, metrics, records


def test_time_response_panels_and_limit_lines(rollout_case, captured, tmp_path):
    _, metrics, records = rollout_case
    limits = figures.EpisodeLimits(min_gap_m=0.02, max_gap_m=0.06, travel_limit_m=0.03)
    figures.plot_time_responses(records, "roughness", tmp_path / "t.png", limits, reference="zero")
    (fig,) = captured
    axes = np.array(fig.axes).reshape(2, 3)  # a row per controller: acceleration, travel, gap
    assert [a.get_ylabel() for a in axes[:, 0]] == ["zero (ref.)", "bang"]
    for row in axes:
        assert _hlines(row[1]) == [-30.0, 30.0] and _hlines(row[2]) == [20.0, 60.0]
        assert row[2].get_ylim()[0] < 20.0 < 60.0 < row[2].get_ylim()[1]
    # the reference drawn behind the other controller's row, not its own
    assert len(axes[1][0].get_lines()) > len(axes[0][0].get_lines())
    assert axes[0][0].get_shared_y_axes().joined(axes[0][0], axes[1][0])


def test_far_limits_are_named_not_drawn(rollout_case, captured, tmp_path):
    _, _, records = rollout_case
    zero = [r for r in records if r.controller == "zero"]  # a 0.3 mm travel, a 35 ± 1 mm gap on the 1 mm step
    figures.plot_time_responses(zero, "step_1mm", tmp_path / "t.png", figures.episode_limits(SHORT))
    _, travel, gap = captured[0].axes
    assert _hlines(travel) == [] and travel.get_title().endswith("limits ±40 mm off scale")
    assert _hlines(gap) == [] and gap.get_title().endswith("limits 5 and 80 mm off scale")
    assert travel.get_ylim()[1] < 5.0  # the response fills its panel


def test_psd_figure_axes(rollout_case, captured, tmp_path):
    _, metrics, _ = rollout_case
    figures.plot_psds(metrics, "roughness", tmp_path / "p.png", reference="zero")
    (fig,) = captured
    axes = [a for a in fig.axes if a.get_visible()]
    assert [a.get_title() for a in axes] == ["zero (reference)", "bang"]
    lo, hi = axes[0].get_ylim()
    assert lo >= hi * 1e-9 * 0.999 and lo > 1e-15
    curve = criteria.utacv_curve()
    assert lo < curve.psd_limit_g2_per_hz.min() < hi  # the criterion in view
    f_lo, f_hi = axes[0].get_xlim()
    assert f_lo > 0 and f_hi <= 100.0 + 1e-9
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("UTACV" in t for t in labels) and any("zero (reference)" in t for t in labels)


def test_write_report_draws_every_figure(rollout_case, captured, tmp_path):
    from PIL import Image

    result, metrics, records = rollout_case
    figs = writer.write_report(tmp_path, result, metrics, records)
    # the time response takes the limits from the env arguments: the raised 26 mm minimum gap
    (time_fig,) = [f for f in captured if f._suptitle.get_text().startswith("Time response") and "roughness"
                   in f._suptitle.get_text()]
    gap_axes = np.array(time_fig.axes).reshape(2, 3)[:, 2]
    assert all(_hlines(ax) == [26.0, pytest.approx(figures.episode_limits().max_gap_m * 1e3, abs=1e-3)]
               for ax in gap_axes)
    assert any(t.get_text() == "ended: contact" for ax in time_fig.axes for t in ax.texts)
    assert figs["headline"] == "figures/headline_wk.png"
    for rel in [figs["headline"], figs["spread"]] + [p for sc in ("step_1mm", "roughness") for p in figs[sc].values()]:
        png = tmp_path / rel
        assert png.stat().st_size > 10_000
        assert Image.open(png).info["dpi"] == pytest.approx((figures.DPI, figures.DPI), abs=0.5)
    text = (tmp_path / "report.md").read_text()
    assert text.index("## Finding") < text.index("figures/headline_wk.png") < text.index("| scenario | controller |")
    assert "figures/time_roughness.png" in text and "figures/psd_step_1mm.png" in text
    assert "- **step_1mm**:" in text and "- **roughness**:" in text
    assert "Episodes ended early in roughness: `zero` (1/2: contact) and `bang` (1/2: contact)" in text
    assert "Actuator command at its bound (share of steps) in step_1mm: `bang` 100 %" in text


# --------------------------------------------------------------------------- learning curve


EVAL_CSV = """num_timesteps,wk_rms_m_s2,contacts,mean_reward,wall_time
20000,1.58,0,-3490.0,2026-12-16T02:35:19
10000,1.92,1,-5328.7,2026-12-16T02:33:59
30000,not-a-number,0,-3000.0,2026-12-16T02:36:41
30000,1.46,0,-3022.7,2026-12-16T02:36:41
30000,1.45,0,-3020.0,2026-12-16T02:37:00
"""


def test_read_evaluations(tmp_path):
    p = tmp_path / "evaluations.csv"
    p.write_text(EVAL_CSV)
    ev = figures.read_evaluations(p)
    assert ev["num_timesteps"].tolist() == [10000, 20000, 30000]  # sorted
    assert ev["wk_rms_m_s2"].tolist() == [1.92, 1.58, 1.45]  # the last row of a step wins; bad rows skipped
    assert ev["contacts"].tolist() == [1, 0, 0] and ev["mean_reward"][0] == pytest.approx(-5328.7)
    empty = tmp_path / "empty.csv"
    empty.write_text(EVAL_CSV.splitlines()[0] + "\n")
    with pytest.raises(ValueError, match="no evaluation rows"):
        figures.read_evaluations(empty)


def test_plot_learning_curve(tmp_path, captured):
    from PIL import Image

    p = tmp_path / "evaluations.csv"
    p.write_text(EVAL_CSV)
    out = tmp_path / "learning_curve.png"
    figures.plot_learning_curve(p, out, baselines={"passive": 2.2, "lqr": 0.86})
    (fig,) = captured
    wk_ax, reward_ax = fig.axes
    assert wk_ax.get_ylabel() == "Wk RMS body acc. [m/s²]" and reward_ax.get_xlabel() == "environment steps"
    assert reward_ax.get_ylabel() == "mean episode reward"
    assert _hlines(wk_ax) == [0.86, 2.2]
    assert {t.get_text() for t in wk_ax.texts} == {"passive", "lqr"}
    trained = wk_ax.get_lines()[0]
    assert trained.get_xdata().tolist() == [10000, 20000, 30000]
    assert wk_ax.get_ylim()[0] < 0.86 and wk_ax.get_ylim()[1] > 2.2  # the baselines in view
    assert any("contacts" in t.get_text() for t in wk_ax.get_legend().get_texts())  # the 10k evaluation
    assert Image.open(out).info["dpi"] == pytest.approx((figures.DPI, figures.DPI), abs=0.5)
