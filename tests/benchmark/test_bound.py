"""The benchmark's ``--bound``: the clairvoyant of each episode through hyperloop_env.plugins, the headroom to it in
report.md / metrics.json and in the suite's leaderboard, and the real clairvoyant's applicability and disk cache."""

from __future__ import annotations

import json

import pytest

from hyperloop_env import POD_ID, benchmark, plugins
from hyperloop_env.benchmark.engine import run_benchmark

FAKE_WK = 0.05


@pytest.fixture
def fake_clairvoyant(monkeypatch):
    """A registered clairvoyant that costs nothing: Wk FAKE_WK where the real one applies, else its reason."""
    from baselines.clairvoyant import applies

    calls = []

    def fake(env_id, env_kwargs, scenario, seed):
        calls.append((scenario, seed))
        ok, why = applies(env_id, env_kwargs)
        if not ok:
            return {"applies": False, "reason": why}
        return {"applies": True, "reason": "", "seed": seed, "wk_rms_m_s2": FAKE_WK, "qp_wk_rms_m_s2": 0.04,
                "open_loop_wk_rms_m_s2": 0.06, "termination": "time_limit", "seconds": 0.0}

    plugins.load_plugins()
    monkeypatch.setattr(plugins, "_CLAIRVOYANT", [fake])
    return calls


def test_report_gains_the_clairvoyant_row_and_the_headroom_to_it(tmp_path, fake_clairvoyant):
    out = tmp_path / "b"
    res = run_benchmark({"passive": "passive"}, POD_ID, {"episode_s": 0.5}, ["roughness"], [1_000_000, 1_000_001],
                        out, progress=False, bound=True, bound_seeds=1)
    assert fake_clairvoyant == [("roughness", 1_000_000)]  # the first seed only
    b = res["meta"]["bound"]["roughness"]
    assert b["applies"] and b["seeds"] == [1_000_000] and b["wk_rms_m_s2"] == FAKE_WK
    passive = next(r["wk_rms_m_s2"] for r in res["rows"] if r["seed"] == 1_000_000)
    assert b["headroom"]["passive"] == pytest.approx(passive / FAKE_WK)
    md = (out / "report.md").read_text()
    assert "| headroom to the bound |" in md and "| clairvoyant (hindsight) |" in md
    assert "not a certified lower bound" in md
    assert json.loads((out / "metrics.json").read_text())["meta"]["bound"]["roughness"]["applies"]


def test_where_it_does_not_apply_the_report_says_why(tmp_path, fake_clairvoyant):
    res = run_benchmark({"passive": "passive"}, POD_ID, {"episode_s": 0.5, "actuators": "ideal"}, ["roughness"],
                        [1_000_000], tmp_path / "b", progress=False, bound=True)
    b = res["meta"]["bound"]["roughness"]
    assert not b["applies"] and "ideal" in b["reason"]
    md = (tmp_path / "b" / "report.md").read_text()
    assert "does not apply here" in md and "| headroom to the bound |" not in md


SMALL = """name: small_bound
zero: passive
references: [lead_pd]
seeds_per_condition: 2
seed_base: 4100000
conditions:
  - name: nominal
    env: {episode_s: 0.5}
  - name: ideal
    env: {episode_s: 0.5, actuators: ideal}
"""


def test_suite_leaderboard_gains_the_headroom_to_the_bound(tmp_path, fake_clairvoyant):
    suite = tmp_path / "s.yaml"
    suite.write_text(SMALL)
    out = tmp_path / "out"
    rc = benchmark.main(["--suite", str(suite), "--controllers", "", "--out", str(out), "--no-progress",
                         "--bootstrap-reps", "100", "--bound", "--bound-seeds", "1"])
    assert rc == 0
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["bound"]["nominal"]["applies"] and not board["bound"]["ideal"]["applies"]
    assert set(board["bound"]["nominal"]["headroom"]) == {"passive", "lead_pd"}
    md = (out / "leaderboard.md").read_text()
    assert "## Headroom to the bound" in md and "does not apply" in md
    assert "| headroom to the bound |" in (out / "report.md").read_text()


def test_bound_seeds_needs_bound(capsys):
    with pytest.raises(SystemExit):
        benchmark.main(["--controllers", "passive", "--bound-seeds", "1"])
    assert "--bound-seeds needs --bound" in capsys.readouterr().err


def test_the_real_clairvoyant_applies_to_the_pod_and_is_cached(tmp_path, monkeypatch):
    """baselines.clairvoyant.episode_clairvoyant: registered, the pod only, and a second call reads the cache."""
    from baselines.clairvoyant import episode_clairvoyant

    monkeypatch.setenv("HYPERLOOP_ENV_CACHE_DIR", str(tmp_path))
    assert plugins.clairvoyant_function() is episode_clairvoyant
    kw = {"episode_s": 0.5}
    assert not episode_clairvoyant("hyperloop_env/QuarterSuspension-v1", kw, "roughness", 1_000_000)["applies"]
    assert "speed profile" in episode_clairvoyant(POD_ID, {**kw, "speed_profile": ([0.0, 1.0], [150.0, 150.1])},
                                                  "roughness", 1_000_000)["reason"]
    first = episode_clairvoyant(POD_ID, kw, "roughness", 1_000_000)
    assert first["applies"] and first["termination"] == "time_limit" and 0 < first["wk_rms_m_s2"] < 1.0
    assert len(list((tmp_path / "clairvoyant").glob("*.json"))) == 1
    assert episode_clairvoyant(POD_ID, kw, "roughness", 1_000_000) == first  # from the cache
    other = episode_clairvoyant(POD_ID, {"episode_s": 0.5, "roughness_A_m": 2e-6}, "roughness", 1_000_000)
    assert other["wk_rms_m_s2"] != first["wk_rms_m_s2"]  # another track: another key
