"""One rule for every writer (issue 25, point 1): each command that writes, against a user's file and a user's directory.

Every command below is run once with its output location naming a file of the user's and once
naming a non-empty directory of the user's (hidden files and a folder whose name starts like our
staging prefix included). Each must refuse (exit status 2, or train.py's clear error; never a
traceback) and leave every byte of the user's things as it was, nothing added beside them.

Where the output flag names a parent folder (``train.py --out``, the sweep's ``--out``), the
user's directory is the run or sweep directory itself (``--name``); ``baselines.tuning
--cache-dir`` is a shared cache folder: a user's directory there is one holding a file of the
user's under the cache's name (``lqr_tuned.json``), which is never replaced.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "models" / "sac_HyperloopPod-v0"


def snapshot(d: Path) -> dict:
    """Every entry under ``d`` (hidden ones included): files with their bytes, directories as such."""
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else "<dir>") for p in sorted(Path(d).rglob("*"))}


def users_file(area: Path) -> Path:
    f = area / "results"
    f.write_text("the user's results\n")
    return f


def users_directory(area: Path, cache_file: str | None = None) -> Path:
    d = area / "mine"
    (d / "sub").mkdir(parents=True)
    (d / "thesis.txt").write_text("three years of work")
    (d / ".hidden").write_text("hidden")
    (d / "sub" / "data.csv").write_text("1,2\n")
    (d / ".hyperloop_env-staging-backup").mkdir()  # the user's folder, merely named like our staging prefix
    (d / ".hyperloop_env-staging-backup" / "copy.txt").write_text("backup")
    if cache_file:
        (d / cache_file).write_text('{"my": "data"}\n')
    return d


def in_process(main, argv) -> tuple[int, str]:
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            rc = main([str(a) for a in argv])
        except SystemExit as e:
            rc = e.code
    return rc, err.getvalue()


def subprocess_train(argv) -> tuple[int, str]:
    r = subprocess.run([sys.executable, "train.py", "--no-progress", *map(str, argv)], cwd=ROOT, check=False,
                       capture_output=True, text=True, timeout=300)
    return r.returncode, r.stderr


# --------------------------------------------------------------------------- the writers


def benchmark(target: Path):
    from hyperloop_env import benchmark as b

    return in_process(b.main, ["--controllers", "passive", "--scenarios", "step_1mm", "--seeds", "1",
                               "--no-progress", "--out", target])


def benchmark_suite(target: Path):
    from hyperloop_env import benchmark as b

    return in_process(b.main, ["--suite", "standard", "--conditions", "nominal", "--seeds-per-condition", "1",
                               "--controllers", "", "--bootstrap-reps", "10", "--no-progress", "--out", target])


def reproduce(target: Path):
    from hyperloop_env import reproduce as r

    return in_process(r.main, ["--out", target, "--only", "passive_linear"])


def speed(target: Path):
    from hyperloop_env import speed as s

    return in_process(s.main, ["--out", target, "--n-envs", "2", "--rounds", "1"])


def tuning(target: Path):
    from baselines import tuning as t

    return in_process(t.main, ["--cache-dir", target, "--seeds", "1", "--budget", "1", "--quiet"])


def train_new_run(target: Path):
    # train.py --out names the parent of the run directory: the run directory itself is <out>/<name>
    if target.is_dir():
        return subprocess_train(["--eval-only", SHIPPED / "model.zip", "--out", target.parent, "--name", target.name,
                                 "--eval-seeds", "1", "--scenarios", "step_1mm"])
    return subprocess_train(["--out", target, "--timesteps", "200", "--no-benchmark"])


def train_resume(target: Path):
    return subprocess_train(["--resume", target, "--timesteps", "200", "--no-benchmark"])


def sweep(target: Path):
    where = (["--out", target.parent, "--name", target.name] if target.is_dir() else ["--out", target])
    return subprocess_train(["--seeds", "0-1", "--timesteps", "200", "--no-benchmark", *where])


FAST = [benchmark, benchmark_suite, reproduce, speed, tuning]
AGENTS = [train_new_run, train_resume, sweep]  # train.py in a fresh process: a few seconds of imports each
#: the sweep's driver imports the most (about 10-15 s on a shared 2-core machine even when it refuses)
COMMANDS = [*FAST, train_new_run, train_resume, pytest.param(sweep, marks=pytest.mark.slow)]


def _check(command, target: Path, area: Path):
    before = snapshot(area)
    rc, err = command(target)
    assert "Traceback" not in err, err
    if command in AGENTS:
        assert rc in (1, 2) and "error:" in err, (rc, err)
    else:
        assert rc == 2, (rc, err)
    assert err.strip(), "refused without saying why"
    assert snapshot(area) == before, "the user's file or directory changed (or something was added beside it)"


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c.__name__)
def test_a_users_file_is_refused_and_untouched(command, tmp_path):
    area = tmp_path / "area"
    area.mkdir()
    _check(command, users_file(area), area)


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c.__name__)
def test_a_users_directory_is_refused_and_untouched(command, tmp_path):
    area = tmp_path / "area"
    area.mkdir()
    d = users_directory(area, cache_file="lqr_tuned.json" if command is tuning else None)
    _check(command, d, area)


@pytest.mark.slow
def test_a_new_training_run_beside_a_users_directory_leaves_it_alone(tmp_path):
    """train.py --out DIR --name NAME where DIR/NAME is the user's: the run goes to NAME_2, the user's bytes stay."""
    import yaml

    area = tmp_path / "area"
    area.mkdir()
    d = users_directory(area)
    conf = tmp_path / "tiny.yml"
    conf.write_text(yaml.safe_dump({"env_kwargs": {"episode_s": 0.5, "max_episode_steps": 100}, "eval_freq": 100,
                                    "eval_seeds": 1, "checkpoint_freq": 100, "learning_starts": 50, "batch_size": 32,
                                    "buffer_size": 2000, "policy_kwargs": "dict(net_arch=[16, 16])"}))
    before = snapshot(d)
    rc, err = subprocess_train(["--algo", "sac", "--config", conf, "--timesteps", "200", "--no-benchmark",
                                "--out", area, "--name", d.name])
    assert rc == 0, err
    assert snapshot(d) == before
    assert (area / f"{d.name}_2" / "model.zip").is_file()
