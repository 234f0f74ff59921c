"""A run's life: resume continues exactly, kills and SIGTERM lose nothing, legacy and foreign run and sweep directories are handled."""

from __future__ import annotations

import csv
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import hyperloop_env  # noqa: F401  (registers the ids)
from agents.train.checkpoints import names
from hyperloop_env.utils.outdir import LOCK_NAME, MANIFEST_NAME, OutputDir, read_manifest

#: every test here runs train.py in a child process
pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]


SHORT = {"episode_s": 0.5, "max_episode_steps": 100}


def _tiny(path: Path, **extra) -> Path:
    hp = {"env_kwargs": dict(SHORT), "eval_freq": 100, "eval_seeds": 1, "checkpoint_freq": 100,
          "learning_starts": 50, "batch_size": 32, "buffer_size": 2000, "policy_kwargs": "dict(net_arch=[16, 16])",
          "benchmark_baselines": ["passive", "lead_pd"]}  # the final benchmark's rows are not what these tests test
    hp.update(extra)
    path.write_text(yaml.safe_dump(hp))
    return path


def _cli(*args, timeout=240) -> subprocess.CompletedProcess:
    args = [str(a) for a in args]
    if "--config" in args and not {"--algo", "--resume", "--eval-only"} & set(args):
        args = ["--algo", "sac", *args]  # the tiny configs here are SAC's (the default algorithm is PPO)
    cmd = [sys.executable, "train.py", "--no-progress", *args]
    return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=timeout)


def _ok(*args, **kw) -> subprocess.CompletedProcess:
    r = _cli(*args, **kw)
    assert r.returncode == 0, f"train.py {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return r


def _snapshot(d: Path, skip=(LOCK_NAME,)) -> dict:
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(Path(d).rglob("*"))
            if p.is_file() and p.name not in skip}


def _same_except(before: dict, after: dict, allowed) -> None:
    """Every file of ``before`` is in ``after`` byte for byte, except those ``allowed(rel)`` says may change."""
    for rel, data in before.items():
        if allowed(rel):
            continue
        assert rel in after, f"{rel} was deleted"
        assert after[rel] == data, f"{rel} was changed"


def _steps(zip_path: Path) -> int:
    from stable_baselines3 import SAC

    return int(SAC.load(zip_path, device="cpu").num_timesteps)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> Path:
    """A finished 200-step SAC run (checkpoints at 100 and 200, no benchmark): copy it before changing it."""
    root = tmp_path_factory.mktemp("hostile")
    conf = _tiny(root / "tiny.yml")
    _ok("--timesteps", 200, "--config", conf, "--out", root, "--name", "run", "--no-benchmark")
    return root / "run"


def _copy(run: Path, dest: Path) -> Path:
    shutil.copytree(run, dest)
    return dest


def test_sweep_directory_has_one_driver_and_refuses_foreign_dirs(tmp_path, capsys):
    from agents import sweep

    conf = _tiny(tmp_path / "tiny.yml")
    argv = ["--algo", "sac", "--seeds", "0-1", "--backend", "local", "--timesteps", "100", "--config", str(conf),
            "--out", str(tmp_path), "--name", "s"]
    sweep_dir = tmp_path / "s"
    with OutputDir(sweep_dir, "sweep", command="the first driver (test)"):
        with pytest.raises(SystemExit) as e:
            sweep.main(argv)
        assert e.value.code == 2
        assert "the first driver (test)" in capsys.readouterr().err
    assert not sweep_dir.exists()  # the holder wrote nothing: its directory went away with it
    foreign = tmp_path / "f"
    foreign.mkdir()
    (foreign / "thesis.txt").write_text("mine")
    before = _snapshot(foreign)
    with pytest.raises(SystemExit) as e:
        sweep.main([*argv[:-1], "f"])
    assert e.value.code == 2 and "thesis.txt" in capsys.readouterr().err
    assert _snapshot(foreign) == before


def _eval_rows(run: Path) -> list[list[str]]:
    with open(run / "evaluations.csv", newline="") as f:
        return [row[:-1] for row in csv.reader(f)]  # without wall_time


def _params(zip_path: Path):
    from stable_baselines3 import SAC

    return SAC.load(zip_path, device="cpu").policy.state_dict()


def test_resumed_run_is_the_uninterrupted_run(tiny_run, tmp_path):
    """200 steps, resume to 400 == 400 steps at once: same in-training evaluations (same seeds), same weights."""
    import torch

    conf = _tiny(tmp_path / "tiny.yml")
    _ok("--timesteps", 400, "--config", conf, "--out", tmp_path, "--name", "full", "--no-benchmark")
    part = _copy(tiny_run, tmp_path / "part")
    r = _ok("--resume", part, "--timesteps", 400, "--no-benchmark")
    assert "from rl_model_200_steps.zip at 200 steps (exactly where it stopped)" in r.stdout
    assert _eval_rows(part) == _eval_rows(tmp_path / "full")
    a, b = _params(tmp_path / "full" / "model.zip"), _params(part / "model.zip")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert json.loads((part / "run.json").read_text())["training_seeds"] == [0]


def test_kill_during_a_checkpoint_write_is_cleaned_up_and_resumed(tiny_run, tmp_path):
    """What SIGKILL during the write of checkpoint 300 leaves: its temporaries, some files renamed into place
    (claimed in the manifest first, as save_checkpoint does) and no marker. The next start removes exactly
    those and resumes from the newest complete checkpoint, 200, exactly."""
    run = _copy(tiny_run, tmp_path / "R")
    ck = run / "checkpoints"
    nm = names(300)
    with OutputDir(run, "train", resume=True) as od:  # stands in for the running trainer
        for f in (nm["model"], nm["vecnormalize"]):
            od.claim(f"checkpoints/{f}")
    shutil.copy(ck / names(200)["model"], ck / nm["model"])
    shutil.copy(ck / names(200)["vecnormalize"], ck / nm["vecnormalize"])
    (ck / f".{nm['replay_buffer']}.tmp-4242").write_bytes(b"\0" * 2_000_000)
    (ck / f".{nm['trainer']}.tmp-4242").write_bytes(b"partial")
    (ck / ".rl_model_300_steps.zip.tmp.zip").write_bytes(b"PK partial")  # the earlier train.py's temporary name
    (run / "notes.txt").write_text("mine")
    (ck / "rl_model_999_steps.zip").write_bytes(b"not train.py's: unlisted")
    before = _snapshot(run)
    r = _ok("--resume", run, "--timesteps", 300, "--no-benchmark")
    assert "removed what an interrupted write left" in r.stdout
    for f in (nm["model"], nm["vecnormalize"], f".{nm['replay_buffer']}.tmp-4242", f".{nm['trainer']}.tmp-4242",
              ".rl_model_300_steps.zip.tmp.zip"):
        assert f in r.stdout, f
    assert "resuming" in r.stdout and "at 200 steps (exactly where it stopped)" in r.stdout
    assert not list(ck.glob(".*tmp*"))
    after = _snapshot(run)
    # the complete checkpoints and everything not train.py's are untouched; 300 is written anew
    _same_except(before, after, lambda rel: "_300_steps" in rel
                 or rel.startswith(("checkpoints/.", "checkpoints/state.json", "checkpoints/rl_model_replay", "tb/"))
                 or rel in ("run.json", "model.zip", "vecnormalize.pkl", "evaluations.csv", MANIFEST_NAME,
                            "config.yml"))
    assert (ck / nm["marker"]).is_file() and _steps(run / "model.zip") == 300
    assert (ck / "rl_model_999_steps.zip").read_bytes() == b"not train.py's: unlisted"


def test_a_run_killed_before_its_first_checkpoint_starts_again(tmp_path):
    conf = _tiny(tmp_path / "tiny.yml", eval_freq=0)
    _ok("--timesteps", 60, "--config", conf, "--out", tmp_path, "--name", "R", "--no-benchmark")
    run = tmp_path / "R"
    ck = run / "checkpoints"
    for f in ck.iterdir():  # as if it had been killed during its first checkpoint
        f.unlink()
    (ck / f".{names(60)['model']}.tmp-77").write_bytes(b"\0" * 1000)
    (run / "model.zip").unlink()
    r = _ok("--resume", run, "--no-benchmark")
    assert "no complete checkpoint: starting the run again from step 0" in r.stdout
    assert _steps(run / "model.zip") == 60 and not (ck / f".{names(60)['model']}.tmp-77").exists()


def test_resume_of_an_older_checkpoint_moves_newer_ones_aside(tiny_run, tmp_path):
    run = _copy(tiny_run, tmp_path / "R")
    before = _snapshot(run)
    r = _ok("--resume", run / "checkpoints" / names(100)["model"], "--timesteps", 150, "--no-benchmark")
    assert "checkpoint 100 has no replay buffer" in r.stderr  # pruned: only the newest keeps one
    assert "moved the checkpoints after step 100 (200)" in r.stdout
    aside = next((run / "checkpoints").glob("superseded-*"))
    assert (aside / names(200)["model"]).read_bytes() == before[f"checkpoints/{names(200)['model']}"]
    rows = _eval_rows(run)
    assert [int(x[0]) for x in rows[1:]] == [100]  # the evaluation at 200 belonged to the superseded part
    assert [int(x[0]) for x in list(csv.reader(open(run / "evaluations_superseded.csv")))[1:]] == [200]


def test_legacy_run_directory_is_adopted_not_refused(tiny_run, tmp_path):
    run = _copy(tiny_run, tmp_path / "R")
    (run / MANIFEST_NAME).unlink()
    (run / "notes.txt").write_text("mine")
    r = _ok("--resume", run, "--timesteps", 250, "--no-benchmark")
    assert "written before train.py kept a manifest" in r.stdout
    files = read_manifest(run)["files"]
    assert "model.zip" in files and "notes.txt" not in files and (run / "notes.txt").read_text() == "mine"


def test_sigterm_checkpoints_and_resume_continues(tmp_path):
    conf = _tiny(tmp_path / "tiny.yml", eval_freq=0)
    cmd = [sys.executable, "train.py", "--no-progress", "--algo", "sac", "--timesteps", "100000", "--config", str(conf),
           "--out", str(tmp_path), "--name", "term", "--no-benchmark"]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ck = tmp_path / "term" / "checkpoints"
    deadline = time.monotonic() + 120
    try:
        while not list(ck.glob("*.complete")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)  # what a cluster scheduler sends before it kills
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (out, err)
    assert "SIGTERM: saving a checkpoint" in err
    state = json.loads((ck / "state.json").read_text())
    assert state["interrupted"] is True
    steps = state["num_timesteps"]
    for part in ("checkpoint", "replay_buffer", "vecnormalize", "trainer"):
        assert (ck / state[part]).is_file(), part
    assert (ck / names(steps)["marker"]).is_file()
    r = _ok("--resume", tmp_path / "term", "--timesteps", steps + 50, "--no-benchmark")
    assert f"at {steps} steps (exactly where it stopped)" in r.stdout
    assert _steps(tmp_path / "term" / "model.zip") == steps + 50
