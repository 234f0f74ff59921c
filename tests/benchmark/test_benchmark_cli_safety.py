"""The benchmark CLI against hostile input: user directories and files refused before any work, nothing lost, no traceback."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hyperloop_env import benchmark
from hyperloop_env.benchmark import engine
from hyperloop_env.utils.outdir import MANIFEST_NAME

ROOT = Path(__file__).resolve().parents[2]


SHIPPED = ROOT / "agents" / "models" / "sac_HyperloopPod-v0"


FAST = ["--seeds", "1", "--scenarios", "step_1mm", "--no-progress"]


def snapshot(d: Path) -> dict:
    """Every file under ``d`` (hidden ones included) with its bytes."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def run_cli(argv, capsys):
    """(exit code, stderr) of the benchmark CLI; argparse errors exit with 2."""
    try:
        rc = benchmark.main(argv)
    except SystemExit as e:
        rc = e.code
    return rc, capsys.readouterr().err


def test_out_naming_the_models_run_directory_deletes_nothing(tmp_path, capsys):
    run = tmp_path / "R"
    shutil.copytree(SHIPPED, run)
    (run / "checkpoints").mkdir()
    (run / "checkpoints" / "ckpt_1000_steps.zip").write_bytes(b"weights")
    before = snapshot(run)
    rc, err = run_cli(["--controllers", "passive", "--model", str(run / "model.zip"), "--out", str(run), *FAST], capsys)
    assert rc == 2 and "is not empty" in err and "nothing was written or deleted" in err
    assert snapshot(run) == before


def test_out_with_user_files_is_refused(tmp_path, capsys):
    d = tmp_path / "mydata"
    (d / "sub").mkdir(parents=True)
    (d / "thesis.txt").write_text("three years of work")
    (d / "sub" / "data.csv").write_text("1,2")
    before = snapshot(d)
    for extra in ([], ["--overwrite"]):
        rc, err = run_cli(["--controllers", "passive", "--out", str(d), *FAST, *extra], capsys)
        assert rc == 2 and "thesis.txt" in err
        assert snapshot(d) == before


def test_out_naming_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "results.txt"
    f.write_text("keep")
    for extra in ([], ["--overwrite"]):
        rc, err = run_cli(["--controllers", "passive", "--out", str(f), *FAST, *extra], capsys)
        assert rc == 2 and "is an existing file" in err
    assert f.read_text() == "keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.txt"]  # no hidden renamed copy


def test_unwritable_out_fails_before_the_evaluation(tmp_path, capsys, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    called = []
    monkeypatch.setattr(engine, "rollout", lambda *a, **k: called.append(1))
    rc, err = run_cli(["--controllers", "passive", "--out", str(blocker / "out"), *FAST], capsys)
    assert rc == 2 and "is a file" in err
    assert not called  # nothing was evaluated


def test_second_writer_fails_fast_naming_the_first(tmp_path, capsys):
    out = tmp_path / "o"
    holder = textwrap.dedent(f"""
        import sys
        from hyperloop_env.utils.outdir import OutputDir
        with OutputDir({str(out)!r}, "benchmark", command="python -m hyperloop_env.benchmark --out o"):
            print("locked", flush=True)
            sys.stdin.readline()
    """)
    p = subprocess.Popen([sys.executable, "-c", holder], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "locked"
        rc, err = run_cli(["--controllers", "passive", "--out", str(out), *FAST], capsys)
        assert rc == 2 and "is being written by 'python -m hyperloop_env.benchmark --out o'" in err
        assert f"pid {p.pid}" in err
    finally:
        p.communicate("\n", timeout=30)


def test_second_run_into_its_own_directory_needs_overwrite_and_then_holds_only_it(tmp_path, capsys):
    out = tmp_path / "o"
    first = ["--controllers", "passive", "--out", str(out), "--seeds", "1", "--scenarios", "step_1mm", "--no-progress"]
    assert run_cli(first, capsys)[0] == 0
    (out / "notes.md").write_text("mine")
    before = snapshot(out)
    second = ["--controllers", "passive,lead", "--out", str(out), "--seeds", "1", "--scenarios", "bump_5mm",
              "--no-progress"]
    rc, err = run_cli(second, capsys)
    assert rc == 2 and "already holds the outputs of an earlier benchmark run" in err
    assert "use --overwrite to replace that run, or a new --out" in err and "Traceback" not in err
    assert snapshot(out) == before  # nothing replaced, nothing mixed
    assert run_cli(second + ["--overwrite"], capsys)[0] == 0
    assert (out / "notes.md").read_text() == "mine"  # the user's file: never touched
    assert "lead" in (out / "metrics.json").read_text()
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert not (out / "figures" / "psd_step_1mm.png").exists()  # the first run's figure: removed
    assert "figures/psd_step_1mm.png" not in manifest["files"] and "figures/psd_bump_5mm.png" in manifest["files"]
    on_disk = {rel for rel in snapshot(out) if not rel.startswith(".hyperloop_env")}
    assert on_disk == set(manifest["files"]) | {"notes.md"}  # exactly the second run's files


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "1000000000"], "--seeds 1000000000 is read as a count of seeds (1,000,000,000 seeds from "
                                "1,000,000), more than the limit of 10,000; for the one seed 1000000000 write "
                                "1000000000-1000000000"),
    (["--seeds", "1000000"], "for the one seed 1000000 write 1000000-1000000"),
    (["--seeds", "20000"], "--seeds 20000: 20,000 seeds is more than the limit of 10,000"),
    (["--seeds", "0-999999999"], "--seeds 0-999999999: 1,000,000,000 seeds is more than the limit of 10,000"),
    (["--backend", "local", "--workers", "100000"], "--workers 100000 is more than the limit of 256"),
])
def test_seed_and_worker_counts_are_bounded_before_any_allocation(tmp_path, capsys, argv, message):
    rc, err = run_cli(["--controllers", "passive", "--out", str(tmp_path / "o"), "--scenarios", "bump_5mm",
                       "--no-progress", *argv], capsys)
    assert rc == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv, message", [
    (["--seeds-per-condition", "99999999"], "--seeds-per-condition 99999999 is more than the limit of 1,024"),
    (["--bootstrap-reps", "1e12"], "--bootstrap-reps 1e12 is more than the limit of 100,000"),
])
def test_suite_counts_are_bounded(tmp_path, capsys, argv, message):
    rc, err = run_cli(["--suite", "standard", "--out", str(tmp_path / "o"), "--no-progress", *argv], capsys)
    assert rc == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_a_user_folder_named_like_a_staging_directory_is_kept(tmp_path, capsys):
    out = tmp_path / "o"
    mine = out / ".hyperloop_env-staging-backup"
    mine.mkdir(parents=True)
    (mine / "precious.txt").write_text("mine")
    before = snapshot(out)
    for extra in ([], ["--overwrite"]):
        rc, err = run_cli(["--controllers", "passive", "--out", str(out), *FAST, *extra], capsys)
        assert rc == 2 and ".hyperloop_env-staging-backup" in err
        assert snapshot(out) == before


@pytest.mark.parametrize("argv, message", [
    (["--reference", "nope"], "--reference 'nope' is not among the controllers evaluated"),
    (["--backend", "local", "--workers", "0"], "--workers: must be an integer >= 1"),
    (["--workers", "2"], "the serial backend has none"),
    (["--env-kwargs", '{"foo": 1}'], "--env-kwargs: unknown argument(s) ['foo']; accepted: ["),
    (["--env-kwargs", '{"roughness_A_m": "nan"}'], "roughness_A_m must be a number"),
    (["--controllers", "passive,nope"], "unknown controller 'nope'"),
])
def test_bad_cli_values_are_errors_without_traceback(tmp_path, capsys, argv, message):
    rc, err = run_cli(["--controllers", "passive", "--out", str(tmp_path / "o"), *FAST, *argv], capsys)
    assert rc == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_model_without_its_normalisation_is_refused(tmp_path, capsys):
    m = tmp_path / "m"
    m.mkdir()
    for name in ("model.zip", "config.yml", "run.json"):
        shutil.copy(SHIPPED / name, m / name)
    rc, err = run_cli(["--controllers", "", "--model", str(m / "model.zip"), "--out", str(tmp_path / "o"), *FAST],
                      capsys)
    assert rc == 2 and "vecnormalize.pkl are missing" in err and "--without-normalization" in err
    assert not (tmp_path / "o").exists()
    rc, _ = run_cli(["--controllers", "", "--model", str(m / "model.zip"), "--out", str(tmp_path / "o"),
                     "--without-normalization", *FAST], capsys)
    assert rc == 0


def test_seed_sentence_follows_the_seeds_used():
    from hyperloop_env.benchmark.report import seed_sentence

    assert "held-out seeds >= 1,000,000" in seed_sentence({"seeds": [1_000_000, 1_000_001]})
    assert "lie in the range the project trains on" in seed_sentence({"seeds": [0, 1]})
    assert "also training seeds" in seed_sentence({"seeds": [1_000_000], "seeds_disjoint_from_training": False})
    assert "disjoint from the training seeds" in seed_sentence({"seeds": [0], "seeds_disjoint_from_training": True})


def test_benchmark_report_does_not_claim_disjoint_seeds_for_low_seeds(tmp_path, capsys):
    out = tmp_path / "o"
    assert run_cli(["--controllers", "passive", "--out", str(out), "--seeds", "0,1", "--scenarios", "step_1mm",
                    "--no-progress"], capsys)[0] == 0
    text = (out / "report.md").read_text()
    assert "disjoint" not in text and "lie in the range the project trains on" in text
