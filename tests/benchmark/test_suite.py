"""Suites (hyperloop_env.benchmark.suite), normalised scores (hyperloop_env.metrics.scores) and the leaderboard."""

from __future__ import annotations

import json
import math
import types
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hyperloop_env
from hyperloop_env import benchmark
from hyperloop_env.metrics import scores
from hyperloop_env.benchmark.suite import SuiteError, load_suite

REQUIRED = ["nominal", "speed_50", "speed_100", "speed_250", "roughness_x0.5", "roughness_x2", "roughness_x4",
            "randomized_20pct", "sensor_noise_x10", "sensor_delay_1", "sensor_delay_4", "actuator_force_-20pct",
            "flat_track", "accelerating", "braking", "step_1mm", "bump_5mm", "white_noise_1mm", "combined_sines"]


@pytest.fixture(scope="module")
def standard():
    return load_suite("standard")


def test_standard_suite_has_the_conditions_and_held_out_seeds(standard):
    names = [c.name for c in standard.conditions]
    assert names == REQUIRED
    seeds = [s for c in standard.conditions for s in c.seeds]
    assert len(seeds) == len(set(seeds)) == 5 * len(REQUIRED)
    # training draws below 1_000_000, in-training evaluation from 1_000_000, the README table 1_000_100-104
    assert min(seeds) >= 2_000_000
    assert standard.zero == "passive" and set(standard.references) == {"lqr", "lqg", "preview_lqr", "mpc"}
    assert standard.condition("flat_track").env_kwargs == {"roughness_A_m": 0.0}
    assert standard.condition("step_1mm").scenario == "step_1mm"
    assert standard.condition("actuator_force_-20pct").env_kwargs["actuators"]["physical_force_limit_N"] == 4000.0


def test_speed_ramps_run_at_the_largest_rate_the_env_accepts(standard):
    env = gym.make(hyperloop_env.POD_ID)
    a_max = env.unwrapped.core.max_acceleration_m_s2
    env.close()
    for name, sign in (("accelerating", 1.0), ("braking", -1.0)):
        (t0, t1), (v0, v1) = standard.condition(name).env_kwargs["speed_profile"]
        rate = (v1 - v0) / (t1 - t0)
        assert rate == pytest.approx(sign * a_max, rel=1e-6)
        env = gym.make(hyperloop_env.POD_ID, **standard.condition(name).env_kwargs)  # accepted
        env.close()
    with pytest.raises(ValueError, match="beyond the pod.s limit"):
        gym.make(hyperloop_env.POD_ID, speed_profile=[[0.0, 5.0], [150.0, 150.0 + 5.0 * a_max * 1.01]])


def _write(tmp_path, text: str):
    p = tmp_path / "mine.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, match", [
    ("name: x\nconditions: [{name: a, colour: red}]\n", "unknown key.*colour"),
    ("name: x\nconditions: [{name: a}, {name: a}]\n", "'a' is used twice"),
    ("name: x\nconditions: [{name: a, seeds: [1, 2]}, {name: b, seeds: [2, 3]}]\n", "seed 2 is used by"),
    ("name: x\nconditions: [{name: a, env: {speed_m_s: -5}}]\n", "condition 'a'.*speed"),
    ("name: x\nconditions: [{name: a, env: {warp: 9}}]\n", "condition 'a'.*warp"),
    ("name: x\nconditions: [{name: a, speed_ramp: {start_m_s: 150, rate_m_s2: fast}}]\n", "rate_m_s2"),
    ("name: x\nconditions: [{name: a, seeds: []}]\n", "seeds"),
    ("name: x\nzero: passive\nreferences: [passive]\nconditions: [{name: a}]\n", "cannot also be a reference"),
    ("name: x\ncolour: red\nconditions: [{name: a}]\n", "unknown key.*colour"),
    ("- just\n- a list\n", "mapping at the top"),
    ("name: x\nconditions: [{name: 'a b'}]\n", "without spaces"),
    ("name: x\nseeds_per_condition: 0\nconditions: [{name: a}]\n", "seeds_per_condition"),
    ("name: x\nseeds_per_condition: 2\nconditions: [{name: a}, {name: b, seeds: [9, 10, 11]}]\n",
     "same number of seeds"),
    ("name: x\nversion: one\nconditions: [{name: a}]\n", "version"),
    ("name: x\nconditions: [{name: a, env: [1]}]\n", "env"),
])
def test_bad_suite_files_are_refused_with_the_key_named(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(SuiteError, match=match) as e:
        load_suite(p)
    assert str(p) in str(e.value)


def test_unknown_suite_name_lists_the_shipped_ones():
    with pytest.raises(SuiteError, match="standard"):
        load_suite("no_such_suite")
    with pytest.raises(SuiteError, match="not found"):
        load_suite("/nonexistent/x.yaml")


def _m(ctrl, cond, seed, wk, termination="time_limit"):
    return types.SimpleNamespace(controller=ctrl, scenario=cond, seed=seed, wk_rms_m_s2=wk, termination=termination)


def _metrics():
    out = []
    for k, (cond, P, B) in enumerate((("c1", 2.0, 0.5), ("c2", 1.0, 0.2))):
        for i in range(4):
            d = 0.01 * (i - 1.5)
            out += [_m("passive", cond, i, P + d), _m("ref_a", cond, i, B + d), _m("ref_b", cond, i, B + 0.3 + d),
                    _m("x", cond, i, (P + B) / 2 + d)]
    return out


def test_scores_are_zero_for_the_zero_and_one_for_the_best_reference():
    t = scores.score_table(_metrics(), ["c1", "c2"], "passive", ["ref_a", "ref_b"])
    for c in ("c1", "c2"):
        assert t["conditions"][c]["best_reference"] == "ref_a"
        assert np.mean(t["scores"]["passive"][c]) == pytest.approx(0.0, abs=1e-12)
        assert np.mean(t["scores"]["ref_a"][c]) == pytest.approx(1.0, abs=1e-12)
        assert np.mean(t["scores"]["x"][c]) == pytest.approx(0.5, abs=1e-12)


def test_an_early_end_is_a_failure_and_a_failing_reference_is_not_the_best():
    ms = _metrics()
    ms = [(_m(m.controller, m.scenario, m.seed, 0.01, "contact") if (m.controller, m.scenario, m.seed) ==
           ("x", "c1", 0) else m) for m in ms]
    # ref_a ends one episode early in c2: ref_b (no early end) is c2's best
    ms = [(_m(m.controller, m.scenario, m.seed, m.wk_rms_m_s2, "travel_limit") if (m.controller, m.scenario,
           m.seed) == ("ref_a", "c2", 3) else m) for m in ms]
    t = scores.score_table(ms, ["c1", "c2"], "passive", ["ref_a", "ref_b"])
    assert t["scores"]["x"]["c1"][0] == scores.FAILURE_SCORE  # a tiny Wk does not save a truncated episode
    assert t["failures"]["x"]["c1"] == 1
    assert t["conditions"]["c2"]["best_reference"] == "ref_b"
    assert t["scores"]["ref_a"]["c2"][3] == scores.FAILURE_SCORE
    worse = [_m("y", "c1", i, 50.0) for i in range(4)]
    t = scores.score_table(ms + worse, ["c1"], "passive", ["ref_a", "ref_b"])
    assert t["scores"]["y"]["c1"] == [scores.FAILURE_SCORE] * 4  # clipped at the floor


def test_the_zero_point_comes_from_whole_episodes_only():
    ms = _metrics()
    # passive leaves the gap range on two seeds of c1 (with a small Wk over its short episode)
    ms = [(_m("passive", "c1", m.seed, 0.1, "gap_range") if (m.controller, m.scenario) == ("passive", "c1")
           and m.seed < 2 else m) for m in ms]
    t = scores.score_table(ms, ["c1", "c2"], "passive", ["ref_a", "ref_b"])
    P = np.mean([m.wk_rms_m_s2 for m in ms if (m.controller, m.scenario) == ("passive", "c1") and m.seed >= 2])
    assert t["conditions"]["c1"]["zero"] == pytest.approx(P)
    assert t["scores"]["passive"]["c1"][:2] == [scores.FAILURE_SCORE] * 2
    every = [(_m("passive", "c2", m.seed, 0.1, "contact") if (m.controller, m.scenario) == ("passive", "c2")
              else m) for m in ms]
    t = scores.score_table(every, ["c2"], "passive", ["ref_a", "ref_b"])
    assert not t["conditions"]["c2"]["scored"] and "no zero point" in t["conditions"]["c2"]["why_not"]


def test_a_rows_interval_does_not_depend_on_the_other_rows():
    t = scores.score_table(_metrics(), ["c1", "c2"], "passive", ["ref_a", "ref_b"])
    full = scores.aggregate(t, reps=200)
    alone = dict(t, scores={"x": t["scores"]["x"]})
    assert scores.aggregate(alone, reps=200)["x"] == full["x"]
    state = np.random.get_state()[1].copy()
    scores.aggregate(t, reps=50)
    assert np.array_equal(np.random.get_state()[1], state)  # the caller's global generator is left as it was


def test_a_condition_without_comfort_to_gain_is_not_scored():
    ms = [_m("passive", "flat", i, 1e-16) for i in range(3)] + [_m("ref_a", "flat", i, 1e-17) for i in range(3)]
    t = scores.score_table(ms, ["flat"], "passive", ["ref_a"])
    assert not t["conditions"]["flat"]["scored"]
    assert "nothing to gain" in t["conditions"]["flat"]["why_not"]
    assert "flat" not in t["scores"]["ref_a"]


def test_aggregates_come_from_rliable_with_stratified_bootstrap_intervals():
    t = scores.score_table(_metrics(), ["c1", "c2"], "passive", ["ref_a", "ref_b"])
    agg = scores.aggregate(t, reps=300)
    assert agg["ref_a"]["iqm"]["value"] == pytest.approx(1.0, abs=0.02)
    assert agg["passive"]["iqm"]["value"] == pytest.approx(0.0, abs=0.02)
    for ctrl in agg:
        for key in scores.AGGREGATES:
            a = agg[ctrl][key]
            assert a["low"] <= a["value"] + 1e-9 and a["value"] <= a["high"] + 1e-9
    assert agg["ref_a"]["optimality_gap"]["value"] == pytest.approx(0.0, abs=0.02)
    assert scores.aggregate(t, reps=300) == agg  # the bootstrap is seeded
    prof = scores.performance_profiles(t, reps=100)
    frac = np.array(prof["profiles"]["x"]["fraction"])
    assert np.all(np.diff(frac) <= 1e-12)  # a survival function
    taus = np.array(prof["taus"])
    assert frac[np.searchsorted(taus, 0.25)] == 1.0 and frac[np.searchsorted(taus, 0.75)] == 0.0


def test_format_interval_rounds_to_the_interval():
    from hyperloop_env.benchmark.leaderboard import format_interval

    assert format_interval(0.81234, 0.7712, 0.8534) == "0.81 [0.77, 0.85]"
    assert format_interval(0.123, 0.123, 0.123) == "0.123"
    assert format_interval(12.345, 11.0, 13.9) == "12 [11, 14]"
    assert format_interval(0.9901, 0.9803, 1.0024) == "0.99 [0.98, 1.00]"
    assert format_interval(math.nan, 0, 1) == "–"


SMALL = """name: small
zero: passive
references: [lqr]
seeds_per_condition: 2
seed_base: 4000000
conditions:
  - name: nominal
  - name: fast
    env: {speed_m_s: 250.0}
  - name: step
    scenario: step_1mm
"""


def test_suite_cli_writes_a_leaderboard(tmp_path):
    suite = _write(tmp_path, SMALL)
    out = tmp_path / "out"
    rc = benchmark.main(["--suite", str(suite), "--controllers", "lead_pd", "--out", str(out), "--no-progress",
                         "--bootstrap-reps", "200"])
    assert rc == 0
    board = json.loads((out / "leaderboard.json").read_text())
    names = [r["controller"] for r in board["rows"]]
    assert set(names) == {"passive", "lqr", "lead_pd"}
    assert names[0] == "lqr"  # the reference scores 1, passive 0, lead_pd between
    rows = {r["controller"]: r for r in board["rows"]}
    assert rows["lqr"]["iqm"]["value"] == pytest.approx(1.0, abs=1e-9)
    assert 0.0 < rows["lead_pd"]["iqm"]["value"] < 1.0
    assert rows["lead_pd"]["beats_lead_pd_in"] is None and len(rows["lqr"]["beats_lead_pd_in"]) == 3
    md = (out / "leaderboard.md").read_text()
    assert md.startswith("# Leaderboard") and "Highest IQM score: **lqr**" in md
    for fig in ("suite_aggregates", "suite_profiles", "suite_condition_scores"):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 10_000
    assert (out / "report.md").is_file() and (out / "scores.csv").is_file()
    seeds = {c["name"]: c["seeds"] for c in board["suite"]["conditions"]}
    assert seeds == {"nominal": [4000000, 4000001], "fast": [4001000, 4001001], "step": [4002000, 4002001]}
    # a directory holding files it did not write is refused before any work, and left as it was
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert benchmark.main(["--suite", str(suite), "--controllers", "", "--out", str(foreign), "--no-progress"]) == 2
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("extra, match", [
    (["--scenarios", "roughness"], "--scenarios cannot be combined with --suite"),
    (["--seeds", "3"], "--seeds cannot be combined"),
    (["--conditions", "nope"], "no condition 'nope'"),
    (["--controllers", "no_such"], "no_such"),
])
def test_suite_cli_refuses_bad_combinations_before_work(tmp_path, capsys, extra, match):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        benchmark.main(["--suite", "standard", "--out", str(out), "--no-progress", *extra])
    assert e.value.code == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_conditions_flag_needs_a_suite(capsys):
    with pytest.raises(SystemExit):
        benchmark.main(["--conditions", "nominal"])
    assert "--conditions needs --suite" in capsys.readouterr().err


SHIPPED_V0 = Path(__file__).resolve().parents[2] / "agents" / "models" / "sac_HyperloopPod-v0" / "model.zip"


def test_a_model_outside_its_training_distribution_is_labelled(tmp_path, capsys):
    """The v0 model (retired dynamics): warned on the CLI, marked in the leaderboard and in the report."""
    suite = _write(tmp_path, SMALL.replace("seeds_per_condition: 2", "seeds_per_condition: 1"))
    out = tmp_path / "out"
    assert benchmark.main(["--suite", str(suite), "--controllers", "", "--model", f"old={SHIPPED_V0}",
                           "--out", str(out), "--no-progress", "--bootstrap-reps", "100"]) == 0
    assert "out of its training distribution in 3 of 3 conditions" in capsys.readouterr().err
    board = json.loads((out / "leaderboard.json").read_text())
    row = next(r for r in board["rows"] if r["controller"] == "old")
    assert row["kind"] == "model" and row["out_of_distribution_conditions"] == ["fast", "nominal", "step"]
    assert row["observes"] == "sensors (learned)"  # read from the loaded model
    assert any("scenario='step_1mm'" in r for r in row["out_of_distribution_reasons"]["step"])
    md = (out / "leaderboard.md").read_text()
    assert "old †" in md and "## Out of the training distribution" in md and "retired" in md
    # the plain benchmark labels it too
    out2 = tmp_path / "bench"
    assert benchmark.main(["--controllers", "passive", "--model", f"old={SHIPPED_V0}", "--scenarios", "step_1mm",
                           "--seeds", "1", "--out", str(out2), "--no-progress"]) == 0
    meta = json.loads((out2 / "metrics.json").read_text())["meta"]
    assert any("retired" in r for r in meta["out_of_distribution"]["old"]["step_1mm"])
    assert "## Out of the training distribution" in (out2 / "report.md").read_text()


def test_a_suite_with_nothing_scored_still_writes_its_leaderboard(tmp_path):
    out = tmp_path / "flat"
    assert benchmark.main(["--suite", "standard", "--conditions", "flat_track", "--seeds-per-condition", "1",
                           "--controllers", "lead_pd", "--out", str(out), "--no-progress"]) == 0
    board = json.loads((out / "leaderboard.json").read_text())
    assert not board["score"]["conditions"]["flat_track"]["scored"]
    assert all(r["iqm"] is None for r in board["rows"])
    assert board["condition_wk_rms_m_s2"]["lead_pd"]["flat_track"] > 1e-4  # the absolute noise floor, reported
    assert "Not scored (flat_track" in (out / "leaderboard.md").read_text()


def test_a_model_may_not_take_the_name_of_a_suite_row(tmp_path, capsys):
    with pytest.raises(SystemExit):
        benchmark.main(["--suite", "standard", "--controllers", "", "--model", f"passive={SHIPPED_V0}",
                        "--out", str(tmp_path / "o"), "--no-progress"])
    assert "two rows are named 'passive'" in capsys.readouterr().err


def test_the_local_backend_gives_the_serial_leaderboard(tmp_path):
    suite = _write(tmp_path, SMALL.replace("seeds_per_condition: 2", "seeds_per_condition: 1"))
    boards = {}
    for backend in ("serial", "local"):
        out = tmp_path / backend
        extra = ["--workers", "2"] if backend == "local" else []
        assert benchmark.main(["--suite", str(suite), "--controllers", "lead_pd", "--out", str(out), "--no-progress",
                               "--bootstrap-reps", "100", "--backend", backend, *extra]) == 0
        b = json.loads((out / "leaderboard.json").read_text())
        for k in ("elapsed_s", "backend"):
            b.pop(k)
        b["finding"] = [line for line in b["finding"]]
        boards[backend] = b
    assert boards["serial"] == boards["local"]


def test_a_suite_with_training_range_seeds_is_not_called_held_out():
    from hyperloop_env.benchmark import leaderboard
    from hyperloop_env.benchmark.report import suite_seeds_phrase

    def board(seeds):
        return {"rows": [], "suite": {"name": "mine", "conditions": [{"name": "a", "seeds": seeds}], "zero": "passive",
                                      "references": ["lqr"]},
                "score": {"failure_score": -1.0, "conditions": {}}}

    low = leaderboard.finding(board([0]))[0]
    assert "held-out" not in low and "1 seeds each" in low and "lie in the range the project trains on" in low
    assert "1 held-out seeds each" in leaderboard.finding(board([4_000_000]))[0]  # as before
    assert suite_seeds_phrase(5, [3_000_000, 12]).startswith("5 seeds each (**seeds below 1,000,000")
    assert suite_seeds_phrase(None, [3_000_000]) == "their own held-out seeds"


def test_a_suite_file_with_seed_zero_is_flagged_in_the_report_and_leaderboard(tmp_path, capsys):
    suite = _write(tmp_path, "name: low\nzero: passive\nreferences: [lqr]\nconditions:\n  - name: a\n"
                             "    scenario: step_1mm\n    seeds: [0]\n")
    assert load_suite(suite).conditions[0].seeds == (0,)  # accepted (a user's suite), but not held out
    out = tmp_path / "out"
    assert benchmark.main(["--suite", str(suite), "--controllers", "", "--out", str(out), "--no-progress",
                           "--bootstrap-reps", "50"]) == 0
    printed = capsys.readouterr().out
    for text in (printed, (out / "leaderboard.md").read_text(), (out / "report.md").read_text()):
        assert "held-out" not in text and "lie in the range the project trains on" in text
