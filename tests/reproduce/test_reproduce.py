"""The reproduction report (hyperloop_env.reproduce): files, keys, and the paper's numbers."""

import json
import math

import control
import numpy as np
import pytest

from hyperloop_env import reproduce
from hyperloop_env.model import track

FIGURES = [
    "fig02_forces_vs_gap.png",
    "fig03_forces_vs_speed.png",
    "fig04_lift_linearisation_error.png",
    "fig06_passive_step.png",
    "fig07_uncertainty_step.png",
    "fig17_quarter_bump_passive.png",
    "fig20_pod_bump_passive.png",
    "fig14_controlled_step.png",
    "fig15_controlled_uncertainty.png",
    "fig16_acceleration_psd_utacv.png",
    "fig17_quarter_bump_controlled.png",
    "fig18_white_noise_controlled.png",
    "fig19_nonlinear_vs_linear_controlled.png",
    "fig20_pod_bump_controlled.png",
    "fig21_pod_combined_sines_controlled.png",
]

CONTROLLED = ("passive", "lead", "lead_pd")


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


def test_rerun_needs_overwrite_then_holds_only_the_new_report_and_keeps_other_files(tmp_path, capsys):
    out = tmp_path / "rep"
    assert reproduce.main(["--out", str(out), "--only", "uncertainty"]) == 0
    first = set(json.loads((out / ".hyperloop_env-manifest.json").read_text())["files"])
    (out / "notes.txt").write_text("mine")
    # a second run into the same directory: refused without --overwrite, nothing changed
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert reproduce.main(["--out", str(out), "--only", "passive_linear"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert reproduce.main(["--out", str(out), "--only", "passive_linear", "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine"  # not written by the reproduction: kept
    data = json.loads((out / "paper.json").read_text())
    assert "passive_poles" in data and "uncertainty" not in data
    # the first run's figures are gone: the directory holds exactly the second run (and the user's file)
    manifest = json.loads((out / ".hyperloop_env-manifest.json").read_text())
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == sorted(manifest["files"] + ["notes.txt"])
    gone = first - set(manifest["files"])
    assert gone and not any((out / f).exists() for f in gone)
    assert str(out) in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_dpi_out_of_range_is_refused_before_work(tmp_path, capsys):
    for bad in ("20000", "0", "-5", "abc"):
        with pytest.raises(SystemExit) as e:
            reproduce.main(["--out", str(tmp_path / "r"), "--dpi", bad])
        assert e.value.code == 2
        assert "--dpi" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_foreign_directory_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "stale.txt").write_text("old")
    assert reproduce.main(["--out", str(out), "--only", "passive_linear"]) == 2
    assert "not empty (stale.txt)" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["stale.txt"]


def test_failed_report_leaves_previous_one(tmp_path, monkeypatch):
    out = tmp_path / "rep"
    assert reproduce.main(["--out", str(out), "--only", "passive_linear"]) == 0
    before = (out / "paper.json").read_bytes()

    def boom(report, directory, dpi):
        (directory / "half.png").write_bytes(b"x")
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(reproduce.writer, "_render_figures", boom)  # write_report looks it up there
    with pytest.raises(RuntimeError, match="plotting failed"):
        reproduce.main(["--out", str(out), "--only", "passive_linear", "--overwrite"])
    assert (out / "paper.json").read_bytes() == before
    assert not (out / "half.png").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]  # staging cleaned up
    assert not any(p.name.startswith(".hyperloop_env-staging") for p in out.iterdir())


# ---------------------------------------------------------------------------
# Controlled results (Fig. 14-21): paper.json keys and what the paper states


def _finite_number(x):
    return isinstance(x, float) and math.isfinite(x)


def test_controlled_keys_and_types(paper):
    for key in ["controlled_step_overshoot_pct", "controlled_step", "controlled_uncertainty", "utacv_met_up_to_hz",
                "controlled_psd", "controlled_quarter_bump", "controlled_white_noise", "pitch_peak_deg",
                "controlled_pod_bump", "controlled_combined_sines"]:
        assert key in paper, key
    for key in ["controlled_step_overshoot_pct", "utacv_met_up_to_hz", "pitch_peak_deg"]:
        assert set(paper[key]) >= set(CONTROLLED), key
        for name in CONTROLLED:
            assert _finite_number(paper[key][name]), (key, name, paper[key][name])
    for name in ("lead", "lead_pd"):
        unc = paper["controlled_uncertainty"][name]
        assert isinstance(unc["all_stable"], bool)
        assert unc["n_cases"] == 9 and len(unc["cases"]) == 9
        assert _finite_number(unc["max_abs_eigenvalue"])
    for name in CONTROLLED:
        assert isinstance(paper["controlled_combined_sines"][name]["stable"], bool)


def test_controlled_step(paper):
    os_ = paper["controlled_step_overshoot_pct"]
    assert os_["passive"] == pytest.approx(paper["step_overshoot_pct"]["secondary"], abs=1.0)  # 200 Hz vs continuous
    # Fig. 14: lead + PD "overdamped"; and in any case far below the passive 71 %
    assert os_["lead_pd"] < 1.0
    assert os_["lead_pd"] < os_["passive"]
    # the lead on z_p with the actuator reacting on the body overshoots more than passive (README explains);
    # with the reaction taken to ground (the paper's m_p-only inner loop) it does not overshoot
    assert os_["lead"] > os_["passive"]
    assert paper["controlled_step"]["lead_overshoot_pct_if_actuator_reaction_to_ground"] < 1.0
    eig = paper["controlled_step"]["closed_loop_max_abs_eigenvalue"]
    assert all(0 < eig[k] < 1 for k in CONTROLLED)  # stable discrete loops
    for k in CONTROLLED:
        assert paper["controlled_step"]["steady_state"][k] == pytest.approx(1.0, abs=2e-3)
    assert paper["controlled_step"]["dominant_mode"]["lead"]["damping_ratio"] < 0.1


def test_controlled_uncertainty(paper):
    for name in ("lead", "lead_pd"):
        unc = paper["controlled_uncertainty"][name]
        assert unc["all_stable"] is True, name  # Fig. 15: stable for every ±20 % corner
        assert unc["max_abs_eigenvalue"] < 1.0
        assert all(c["stable"] and c["max_abs_eigenvalue"] < 1 for c in unc["cases"])
        assert (unc["cases"][0]["m_p_factor"], unc["cases"][0]["m_s_factor"], unc["cases"][0]["Lambda_L_factor"]) \
            == (1.0, 1.0, 1.0)
    assert paper["controlled_uncertainty"]["lead_pd"]["overshoot_pct_range"][1] < 1.0  # stays overdamped


def test_controlled_psd(paper):
    met = paper["utacv_met_up_to_hz"]
    for k in CONTROLLED:
        assert 0.5 <= met[k] <= 20.0, (k, met[k])
    assert met["lead_pd"] > met["passive"] > met["lead"]
    psd = paper["controlled_psd"]
    assert all(psd["utacv_worst_ratio"][k] > 1 for k in CONTROLLED)  # "the criterion is still exceeded"
    assert psd["wk_rms_m_s2"]["lead_pd"] < psd["wk_rms_m_s2"]["passive"] < psd["wk_rms_m_s2"]["lead"]
    # the 200 Hz loop and the continuous loop agree on where the criterion first fails (within 0.1 Hz)
    for k in CONTROLLED:
        assert psd["utacv_met_up_to_hz_continuous"][k] == pytest.approx(met[k], abs=0.1)


def test_controlled_time_simulations(paper):
    qb = paper["controlled_quarter_bump"]
    # the passive episode through the env is the same kernel as the passive section's direct simulation
    # (to the float32 rounding of the env's observations)
    assert qb["passive"]["peak_z_s_nonlinear_m"] == pytest.approx(
        paper["quarter_bump"]["peak_secondary_displacement_m"]["nonlinear"], rel=1e-6)
    assert qb["lead_pd"]["peak_z_s_over_bump"] < 0.5 < 1.0 < qb["passive"]["peak_z_s_over_bump"]  # Fig. 17
    for k in CONTROLLED:
        assert qb[k]["termination"] == "time_limit"
        assert 0.0 < qb[k]["nonlinear_vs_linear_rel_diff"] < 0.25, k  # Fig. 19: "slightly bigger"
    wn = paper["controlled_white_noise"]
    assert wn["lead_pd"]["rms_z_s_m"] < 0.25 * wn["lead_pd"]["rms_z_t_m"]  # Fig. 18: "much smaller than the input"
    assert wn["lead_pd"]["rms_z_s_m"] < wn["passive"]["rms_z_s_m"]
    pitch = paper["pitch_peak_deg"]
    assert pitch["passive"] == pytest.approx(paper["pod_bump"]["peak_pitch_deg"], rel=1e-6)
    assert pitch["passive"] < 0.04  # Fig. 20
    assert pitch["lead_pd"] < 0.01  # Fig. 20, controlled
    assert pitch["lead"] > pitch["passive"]  # the lead on z_p: see the README row
    assert paper["controlled_pod_bump"]["lead_pd"]["pitch_settling_s"] < 1.0
    cs = paper["controlled_combined_sines"]
    for k in CONTROLLED:
        assert cs[k]["stable"] is True  # Fig. 21: "the vehicle remains stable"
        assert cs[k]["slow_pitch_over_track_slope"] == pytest.approx(1.0, abs=0.15)  # pitch follows the slope
        assert cs[k]["slow_pitch_r2"] > 0.8


def test_readme_has_controlled_rows(report_dir):
    readme = (report_dir / "README.md").read_text()
    for text in ["Controlled unit-step overshoot", "UTACV met from 0.5 Hz", "3-DOF bump: peak pitch", "ideal actuators"]:
        assert text in readme, text


# ---------------------------------------------------------------------------
# The linear analysis agrees with the env


@pytest.fixture(scope="module")
def linear_env():
    env = reproduce.make_paper_env(reproduce.ReproConfig(), linear=True, episode_s=2.0)
    yield env
    env.close()


@pytest.mark.parametrize("name", ["lead", "lead_pd"])
def test_sampled_closed_loop_is_the_controllers_closed_loop(linear_env, name):
    ctrl = reproduce.make_paper_controller(name, linear_env)
    assert ctrl.options["measurement"] == "z_p"
    cl, _ = reproduce.sampled_closed_loop(ctrl)
    ref = ctrl.closed_loop()
    for a, b in ((cl.A, ref.A), (cl.B, ref.B), (cl.C, ref.C), (cl.D, ref.D)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", reproduce.CONTROLLED)
def test_env_step_matches_discrete_closed_loop(linear_env, name):
    """A 1 mm track step at x = 0 (t = 0, a sample) run through the linear env equals the closed loop's step."""
    ctrl = reproduce.make_paper_controller(name, linear_env)
    rec = reproduce.run_env_episode(linear_env, ctrl, track.step(1e-3, 0.0))
    n = rec["t_s"].size
    cl, _ = reproduce.sampled_closed_loop(ctrl)
    y = control.forced_response(cl, 0.005 * np.arange(n + 1), np.ones(n + 1)).outputs
    z_s = y[cl.output_labels.index("z_s")][1:]  # the env's record k is the sample after step k
    np.testing.assert_allclose(rec["z_s"][:, 0] / 1e-3, z_s, atol=2e-4)
