"""The reproduction report (reproduce.py): files, keys, and the paper's numbers."""

import json

import pytest

from hyperloop_env import reproduce

FIGURES = [
    "fig02_forces_vs_gap.png",
    "fig03_forces_vs_speed.png",
    "fig04_lift_linearisation_error.png",
    "fig06_passive_step.png",
    "fig07_uncertainty_step.png",
    "fig17_quarter_bump_passive.png",
    "fig20_pod_bump_passive.png",
]


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro") / "report"
    assert reproduce.main(["--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def paper(report_dir):
    return json.loads((report_dir / "paper.json").read_text())


def test_files_written(report_dir, capsys):
    for name in FIGURES:
        path = report_dir / name
        assert path.is_file(), name
        assert path.stat().st_size > 10_000, name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    readme = (report_dir / "README.md").read_text()
    assert "| quantity | paper | reproduced | note |" in readme
    for name in FIGURES:
        assert f"]({name})" in readme
    # nothing left behind next to the report
    assert sorted(p.name for p in report_dir.parent.iterdir()) == ["report"]


def test_paper_json_keys(paper):
    for key in ["passive_poles", "passive_damping_ratio", "Gp_zeros", "Gs_zeros", "k_m_star_N_per_m",
                "equilibrium_gap_m", "step_overshoot_pct", "uncertainty", "nonlinear_vs_linear_bump_rel_diff"]:
        assert key in paper, key
    assert set(paper["step_overshoot_pct"]) >= {"primary", "secondary"}
    assert set(paper["uncertainty"]) >= {"max_real_pole", "all_stable"}


def test_paper_json_values(paper):
    poles = paper["passive_poles"]
    assert len(poles) == 4 and all(len(p) == 2 for p in poles)
    expected = [[-3.54, 19.2], [-3.54, -19.2], [-23.6, 0.0], [-1015.4, 0.0]]
    for (re, im), (pre, pim) in zip(poles, expected):
        assert abs(re - pre) <= (0.005 if pre == -3.54 else 0.05)
        assert abs(im - pim) <= 0.05
    assert round(paper["passive_damping_ratio"], 3) == 0.182
    (z1, z2) = paper["Gp_zeros"]
    assert abs(z1[0] + 19.0) < 0.5 and abs(abs(z1[1]) - 15.9) <= 0.05 and z1[1] == -z2[1]
    assert len(paper["Gs_zeros"]) == 1 and abs(paper["Gs_zeros"][0][0] + 16.1) <= 0.05
    assert paper["k_m_star_N_per_m"] == pytest.approx(7.405e5)
    assert paper["equilibrium_gap_m"] == pytest.approx(0.0360, abs=5e-5)
    assert paper["step_overshoot_pct"]["secondary"] == pytest.approx(71.0, abs=1.0)
    assert paper["step_overshoot_pct"]["primary"] == pytest.approx(52.0, abs=1.0)
    unc = paper["uncertainty"]
    assert unc["all_stable"] is True
    assert unc["max_real_pole"] < 0
    assert unc["n_cases"] == 9 and len(unc["cases"]) == 9
    # the paper: the nonlinear model has a "slightly bigger amplitude"
    assert 0.0 < paper["nonlinear_vs_linear_bump_rel_diff"] < 0.25
    assert paper["pod_bump"]["peak_pitch_deg"] < 0.04  # section 4, Fig. 20 (passive)
    assert paper["meta"]["config"]["speed_m_s"] == 150.0


def test_existing_report_is_replaced(tmp_path, capsys):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    assert reproduce.main(["--out", str(out), "--only", "passive_linear"]) == 0
    assert not (out / "stale.txt").exists()
    data = json.loads((out / "paper.json").read_text())
    assert "passive_poles" in data and "uncertainty" not in data
    assert str(out) in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_failed_report_leaves_previous_one(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "paper.json").write_text("{}")

    def boom(report, directory, dpi):
        (directory / "half.png").write_bytes(b"x")
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(reproduce, "_render_figures", boom)
    with pytest.raises(RuntimeError, match="plotting failed"):
        reproduce.main(["--out", str(out), "--only", "passive_linear"])
    assert (out / "paper.json").read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # temporary directory cleaned up
