"""The hardware study: its CLI refuses bad input before work, resumes, writes points.csv; Wk never rises when only
the force limit or the actuator's bandwidth grows (the sanity check, and that it catches a real rise)."""

from __future__ import annotations

import csv

import pytest

from baselines.hardware_study import cli
from baselines.hardware_study import grid as hgrid
from baselines.hardware_study.grid import HardwarePoint
from baselines.hardware_study.study import StudyConfig, collect_rows, monotonicity_violations, run_unit, units_of

SEEDS = (8_600_000, 8_600_001, 8_600_002)


@pytest.mark.parametrize("argv, message", [
    (["--backend", "threads"], "--backend"),
    (["--seeds", "5-6"], "held out"),
    (["--episode-s", "0.1"], "--episode-s"),
    (["--controllers", "lqg,magic"], "unknown controller"),
    (["--workers", "0"], "--workers"),
])
def test_cli_refuses_bad_input_before_work(tmp_path, capsys, argv, message):
    out = tmp_path / "study"
    with pytest.raises(SystemExit) as e:
        cli.main(["--out", str(out)] + argv)
    assert e.value.code == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_point_validation_and_keys():
    with pytest.raises(ValueError, match="force_limit_N"):
        HardwarePoint(force_limit_N=-1.0)
    a, b = HardwarePoint(), HardwarePoint(force_limit_N=10_000.0)
    assert a.key != b.key and a.key == HardwarePoint().key
    assert len(hgrid.quick_grid()) == 4 and len(set(hgrid.default_grid())) == len(hgrid.default_grid())
    kw = a.env_kwargs(2.0)
    assert kw["actuators"]["physical_force_limit_N"] == 5_000.0 and kw["speed_m_s"] == 150.0


def test_resumes_and_writes_points_csv(tmp_path, monkeypatch, capsys):
    """A one-point study (passive only): the unit is written once, a rerun skips it, other settings are refused."""
    monkeypatch.setattr(cli, "quick_grid", lambda: [HardwarePoint()])
    out = tmp_path / "s"
    args = ["--out", str(out), "--quick", "--backend", "serial", "--controllers", "passive", "--episode-s", "0.5",
            "--no-figures"]
    assert cli.main(args) == 0
    units = list((out / "units").glob("*.json"))
    assert len(units) == 1
    mtime = units[0].stat().st_mtime_ns
    with open(out / "points.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["controller"] for r in rows] == ["passive"]
    for col in ("force_limit_N", "bandwidth_hz", "damper_bandwidth_hz", "speed_m_s", "wk_rms_m_s2",
                "utacv_worst_ratio", "utacv_met_up_to_hz", "sperling_wz", "mean_actuator_power_W",
                "mean_damper_power_W", "actuator_energy_J_per_km"):
        assert col in rows[0]
    assert float(rows[0]["mean_damper_power_W"]) > 0
    assert "Hardware study" in (out / "README.md").read_text()
    capsys.readouterr()
    assert cli.main(args) == 0
    assert "1 already done" in capsys.readouterr().err
    assert units[0].stat().st_mtime_ns == mtime
    with pytest.raises(SystemExit):
        cli.main(args[:-3] + ["--episode-s", "1.0", "--no-figures"])  # other settings: refused, not mixed


def _rows(points, controllers, tune=True):
    cfg = StudyConfig(seeds=SEEDS, episode_s=1.0, controllers=controllers, tune=tune)
    results = [run_unit(p, c, cfg) for p, c in units_of(points, cfg)]
    return collect_rows(results, points)


def test_wk_never_rises_with_force_or_bandwidth():
    """preview_lqr and mpc, re-designed per point, on a 2 x 2 grid of force limit and actuator bandwidth."""
    pts = [HardwarePoint(force_limit_N=f, bandwidth_hz=b) for f in (5_000.0, 20_000.0) for b in (30.0, 100.0)]
    rows = _rows(pts, ("preview_lqr", "mpc"))
    assert len(rows) == 8
    assert monotonicity_violations(rows) == []
    # and the grid is not flat: more force helps both
    wk = {(r["controller"], r["force_limit_N"], r["bandwidth_hz"]): r["wk_rms_m_s2"] for r in rows}
    for c in ("preview_lqr", "mpc"):
        assert wk[(c, 20_000.0, 30.0)] < wk[(c, 5_000.0, 30.0)]


def test_the_check_catches_a_redesign_that_gets_worse(monkeypatch):
    """lqg at its default options (untuned) re-designed for a faster actuator is worse (measured 0.79 -> 1.23 m/s²
    at 5 kN, 30 -> 100 Hz): the check flags it; the study's default tunes lqg per point, which removes it."""
    monkeypatch.setenv("HYPERLOOP_ENV_LQR_AUTOTUNE", "0")
    pts = [HardwarePoint(bandwidth_hz=b) for b in (30.0, 100.0)]
    rows = _rows(pts, ("lqg",), tune=False)
    v = monotonicity_violations(rows)
    assert len(v) == 1 and v[0]["field"] == "bandwidth_hz"
    # a synthetic row set with no rise has none
    flat = [dict(r, wk_rms_m_s2=1.0, wk_rms_by_seed=";".join(f"{s}:1.0" for s in SEEDS)) for r in rows]
    assert monotonicity_violations(flat) == []
