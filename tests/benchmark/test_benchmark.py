"""The shared evaluator and the benchmark CLI (hyperloop_env.metrics.evaluation, .benchmark)."""

import json
import math

import numpy as np
import pytest

import hyperloop_env
from hyperloop_env import benchmark
from hyperloop_env.metrics import evaluation

SHORT = {"episode_s": 2.0, "max_episode_steps": 400}


class Zero:
    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.zeros((np.atleast_2d(obs).shape[0], 4), np.float32), state


def test_rollout_records_info_signals_and_matches_single_env():
    import gymnasium as gym

    recs = evaluation.rollout(Zero(), hyperloop_env.POD_ID, SHORT, "roughness", [11, 12])
    assert [r.seed for r in recs] == [11, 12]
    env = gym.make(hyperloop_env.POD_ID, **SHORT)
    env.reset(seed=12)
    acc = []
    for _ in range(recs[1].length):
        _, _, te, tr, info = env.step(np.zeros(4, np.float32))
        acc.append(info["body_acc_m_s2"])
    np.testing.assert_array_equal(np.array(acc), recs[1].signals["body_acc_m_s2"])


def test_metrics_are_finite_and_consistent():
    (rec,) = evaluation.rollout(Zero(), hyperloop_env.POD_ID, SHORT, "roughness", [3])
    m = evaluation.episode_metrics(rec)
    assert m.peak_body_acc_m_s2 >= m.rms_body_acc_m_s2 > 0
    assert m.wk_rms_m_s2 > 0 and math.isfinite(m.sperling_wz)
    assert m.utacv_worst_ratio > 0 and m.min_air_gap_m > 0
    assert m.rms_actuator_force_N == 0.0  # the zero policy is passive
    assert not m.contact and m.termination == "time_limit"


def test_metrics_carry_wb_continuous_comfort_and_cost():
    import gymnasium as gym

    (rec,) = evaluation.rollout(Zero(), hyperloop_env.POD_ID, {}, "roughness", [3])  # default 5 s episode
    m = evaluation.episode_metrics(rec)
    # Wb (ISO 2631-4) and Wk (ISO 2631-1) differ but are of the same size on a broadband ride
    assert m.wb_rms_m_s2 > 0 and 0.7 < m.wb_rms_m_s2 / m.wk_rms_m_s2 < 1.3
    # one 5 s window in a 5 s episode: C_Cz max is the episode's Wb RMS
    assert m.episode_length_s == pytest.approx(5.0)
    assert m.en12299_ccz_m_s2 == pytest.approx(m.wb_rms_m_s2, rel=1e-9)
    # the cost is NaN exactly when the env puts no "cost" in info (works before and after it does)
    env = gym.make(hyperloop_env.POD_ID)
    env.reset(seed=3)
    has_cost = "cost" in env.step(np.zeros(4, np.float32))[-1]
    env.close()
    assert (rec.cost is not None) == has_cost
    if has_cost:
        assert m.total_cost >= 0 and 0 <= m.cost_violation_steps <= rec.length
    else:
        assert math.isnan(m.total_cost) and math.isnan(m.cost_violation_steps)


def test_summary_has_ci_and_paired_differences():
    ms = []
    for name, pol in (("a", Zero()), ("b", Zero())):
        ms += evaluation.evaluate(pol, hyperloop_env.POD_ID, SHORT, ["bump_5mm"], [1, 2, 3], name=name)[0]
    s = evaluation.summarize(ms, reference="a")
    e = s["b"]["bump_5mm"]
    assert e["n_seeds"] == 3 and e["wk_rms_m_s2"]["ci95"] == pytest.approx(0.0, abs=1e-12)
    assert e["vs_a"]["wk_rms_m_s2"]["mean_difference"] == pytest.approx(0.0, abs=1e-12)
    assert e["vs_a"]["wb_rms_m_s2"]["mean_difference"] == pytest.approx(0.0, abs=1e-12)
    assert e["wb_rms_m_s2"]["mean"] > 0


def test_run_benchmark_writes_report_whole(tmp_path):
    out = tmp_path / "bench"
    res = benchmark.run_benchmark({"passive": "passive", "lqr": "lqr"}, hyperloop_env.POD_ID, SHORT,
                                  ["roughness"], [1_000_000, 1_000_001], out, reference="passive", progress=False)
    assert (out / "report.md").is_file() and (out / "metrics.csv").is_file()
    data = json.loads((out / "metrics.json").read_text())
    assert len(data["rows"]) == 4
    assert (out / "figures" / "psd_roughness.png").stat().st_size > 10_000
    header = (out / "metrics.csv").read_text().splitlines()[0].split(",")
    for col in ("wk_rms_m_s2", "wb_rms_m_s2", "en12299_ccz_m_s2", "total_cost", "cost_violation_steps"):
        assert col in header and col in data["rows"][0]
    md = (out / "report.md").read_text()
    assert "Wb RMS [m/s²]" in md and "Δ Wb vs passive" in md and "total cost" in md
    # LQR is better than passive on the same tracks
    s = res["summary"]
    assert s["lqr"]["roughness"]["wk_rms_m_s2"]["mean"] < s["passive"]["roughness"]["wk_rms_m_s2"]["mean"]
    assert not list(tmp_path.glob(".bench.tmp-*"))


def test_failed_benchmark_leaves_no_partial_report(tmp_path):
    class Broken:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        benchmark.run_benchmark({"x": Broken()}, hyperloop_env.POD_ID, SHORT, ["roughness"], [1], tmp_path / "b",
                                progress=False)
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("args, word", [
    (["--controllers", "nope"], "nope"),
    (["--scenarios", "mars"], "mars"),
    (["--env", "hyperloop_env/Nope-v0"], "Nope-v0"),
    (["--model", "missing.zip"], "missing.zip"),
])
def test_cli_errors_name_the_bad_input(args, word, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        benchmark.main(args + ["--out", str(tmp_path / "o"), "--no-progress"])
    assert e.value.code != 0
    assert word in capsys.readouterr().err
