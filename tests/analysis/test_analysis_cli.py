"""The analysis CLI refuses bad input before any work; robustness perturbs the right parameter; per-pod tracks."""

from __future__ import annotations

import csv
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import hyperloop_env
from hyperloop_env.analysis import cli, robustness
from hyperloop_env.analysis.policies import controller_policy
from hyperloop_env.model import track as trk
from hyperloop_env.model.params import ActuatorParams, VehicleParams

POD = hyperloop_env.POD_ID


@pytest.mark.parametrize("argv, message", [
    (["frequency", "--controller", "nope"], "unknown controller 'nope'"),
    (["frequency"], "nothing to analyse"),
    (["frequency", "--controller", "passive", "--f-min", "5", "--f-max", "2"], "must be below --f-max"),
    (["frequency", "--controller", "passive", "--f-max", "150"], "--f-max must be in"),
    (["frequency", "--controller", "passive", "--amplitude", "-1"], "--amplitude must be in"),
    (["frequency", "--controller", "passive", "--frequencies", "0"], "must be an integer >= 1"),
    (["frequency", "--controller", "passive", "--window", "2"], "less than one period"),
    (["frequency", "--controller", "passive", "--frequencies", "400", "--window", "200"], "pod-steps, above the limit"),
    (["frequency", "--controller", "passive", "--env-kwargs", "[1]"], "must be a JSON object"),
    (["frequency", "--controller", "passive", "--env-kwargs", '{"speed_m_s": -1}'], "speed_m_s"),
    (["frequency", "--controller", "passive", "--env", "hyperloop_env/QuarterSuspension-v1"], "for the pod"),
    (["frequency", "--model", "/nonexistent/model.zip"], "model file not found"),
    (["robustness", "--controller", "passive", "--parameters", "m_x"], "unknown"),
    (["robustness", "--controller", "passive", "--errors=-120,0"], "each error must be in"),
    (["robustness", "--controller", "passive", "--errors", "a,b"], "comma-separated numbers"),
    (["robustness", "--controller", "passive", "--seeds", "1000"], "more than the limit"),
])
def test_bad_input_refused_before_any_work(argv, message, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        cli.main(argv + ["--out", str(out)])
    assert e.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_foreign_directory_refused_and_left_alone(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep")
    assert cli.main(["frequency", "--controller", "passive", "--quick", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_frequency_cli_writes_the_tables(tmp_path):
    out = tmp_path / "a"
    argv = ["frequency", "--controller", "passive", "--f-min", "1", "--f-max", "20", "--frequencies", "3",
            "--window", "1", "--settle", "1", "--no-progress", "--out", str(out)]
    assert cli.main(argv) == 0
    with open(out / "transmissibility.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["source"] for r in rows} == {"stepped_sine", "linear"}
    assert {r["excitation"] for r in rows if r["source"] == "linear"} == {"track", "heave", "pitch"}
    heave = [r for r in rows if r["output"] == "body_acc_heave" and r["source"] == "stepped_sine"]
    assert len(heave) == 3 and all(float(r["gain"]) > 0 and r["amplitude_m"] == "0.0001" for r in heave)
    assert (out / "margins.csv").is_file() and (out / "figures" / "transmissibility.png").is_file()
    assert cli.main(argv) == 2  # a second run into the same directory: refused without --overwrite
    assert cli.main(argv + ["--overwrite"]) == 0


def test_perturbed_env_kwargs_change_one_parameter():
    v0 = VehicleParams()
    kw = robustness.perturbed_env_kwargs({}, "m_s", 20.0)
    assert kw["vehicle"].body_mass_kg == pytest.approx(1.2 * v0.body_mass_kg)
    assert kw["vehicle"].spacing_m == pytest.approx(v0.spacing_m)  # the mounts stay
    kw = robustness.perturbed_env_kwargs({}, "m_p", -30.0)
    assert kw["vehicle"].corner.primary_mass_kg == pytest.approx(0.7 * v0.corner.primary_mass_kg)
    kw = robustness.perturbed_env_kwargs({}, "k_s", 10.0)
    assert kw["vehicle"].corner.secondary_stiffness_N_per_m == pytest.approx(1.1 * v0.corner.secondary_stiffness_N_per_m)
    kw = robustness.perturbed_env_kwargs({}, "lift", 10.0)
    c = kw["vehicle"].corner
    assert c.levitation.lift_coefficient_N == pytest.approx(1.1 * v0.corner.levitation.lift_coefficient_N)
    assert c.equilibrium_gap_m == pytest.approx(v0.corner.equilibrium_gap_m)
    kw = robustness.perturbed_env_kwargs({"actuators": "physical"}, "actuator_bandwidth", -30.0)
    assert kw["actuators"].bandwidth_hz == pytest.approx(0.7 * ActuatorParams().bandwidth_hz)
    env = gym.make(POD, **kw)
    assert env.unwrapped.core.actuators.bandwidth_hz == pytest.approx(21.0)
    env.close()


def test_robustness_rows_use_the_nominal_design_on_the_perturbed_plant():
    ap = controller_policy("lead", POD, {"episode_s": 1.0})
    design = ap.policy.discrete_realisation().D.copy()
    rows = robustness.robustness_rows(ap, POD, ("m_s",), (-30.0, 0.0, 30.0), seeds=[1_000_000])
    assert [r.error_pct for r in rows] == [-30.0, 0.0, 30.0]
    w = [r.wk_rms_m_s2 for r in rows]
    assert len(set(w)) == 3 and all(x > 0 for x in w)  # the plant changed, so did the response
    np.testing.assert_array_equal(ap.policy.discrete_realisation().D, design)  # the controller did not


def test_vector_env_takes_one_track_per_pod():
    venv = gym.make_vec(POD, num_envs=2, vectorization_mode="vector_entry_point", episode_s=0.5)
    tracks = [trk.sines([1e-3], [2.0]), trk.sines([2e-3], [5.0])]
    venv.reset(seed=0, options={"tracks": tracks})
    feats = venv.unwrapped.core.feats
    assert feats[0, 0, 1] == 1e-3 and feats[1, 0, 1] == 2e-3
    with pytest.raises(ValueError, match="sequence of 2 TrackProfiles"):
        venv.reset(seed=0, options={"tracks": tracks[:1]})
    with pytest.raises(TypeError, match="entry 1"):
        venv.reset(seed=0, options={"tracks": [tracks[0], "x"]})
    with pytest.raises(ValueError, match="not both"):
        venv.reset(seed=0, options={"tracks": tracks, "track": tracks[0]})
    venv.close()
    env = gym.make(POD, episode_s=0.5)
    env.reset(seed=0, options={"tracks": tracks[1:]})
    assert env.unwrapped.core.feats[0, 0, 1] == 2e-3
    env.close()


def test_write_analysis_returns_markdown_and_figures(tmp_path):
    from hyperloop_env.analysis import sweep, write_analysis

    rep = write_analysis({"passive": "passive"}, POD, {}, tmp_path,
                         plan=sweep.plan_sweep(1.0, 20.0, 3, window_s=1.0, settle_s=1.0))
    assert "transmissibility_passive.png" in rep.markdown and "above the UTACV limit" in rep.markdown
    for rel in rep.files:
        assert (tmp_path / rel).is_file(), rel
    assert dataclasses.is_dataclass(rep)
