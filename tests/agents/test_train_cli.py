"""train.py's command line against careless input: eval-only runs, configs, flags and run directories refused or named before any work."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import hyperloop_env  # noqa: F401  (registers the ids)
from agents import config as cfg
from hyperloop_env.utils.outdir import HELP_TEXT, LOCK_NAME, MANIFEST_NAME, OutputDir, read_manifest

REPO = Path(__file__).resolve().parents[2]


SHORT = {"episode_s": 0.5, "max_episode_steps": 100}


POD = "hyperloop_env/HyperloopPod-v1"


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


def _refused(r: subprocess.CompletedProcess, *needles: str, code: int = 2):
    assert r.returncode == code, (r.returncode, r.stdout, r.stderr)
    assert "train.py: error:" in r.stderr and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in r.stderr, (n, r.stderr)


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


def test_eval_only_into_the_run_it_evaluates_is_refused(tiny_run, tmp_path):
    run = _copy(tiny_run, tmp_path / "R")
    before = _snapshot(tmp_path)
    r = _cli("--eval-only", run / "model.zip", "--out", tmp_path, "--name", "R", "--eval-seeds", 1,
             "--scenarios", "roughness")
    _refused(r, str(run), "holds the outputs of 'train'", "--overwrite")
    assert _snapshot(tmp_path) == before


def test_eval_only_with_overwrite_replaces_only_listed_files(tiny_run, tmp_path):
    run = _copy(tiny_run, tmp_path / "R")
    (run / "notes.txt").write_text("my notes")
    (run / "report.md").write_text("my own report, not train.py's")
    before = _snapshot(tmp_path)
    args = ("--eval-only", run / "model.zip", "--out", tmp_path, "--name", "R", "--eval-seeds", 1,
            "--scenarios", "roughness", "--overwrite")
    r = _cli(*args)
    _refused(r, "report.md", "does not list", code=1)  # a file the manifest does not list is in the way
    assert _snapshot(tmp_path) == before
    (run / "report.md").unlink()
    before = _snapshot(tmp_path)
    _ok(*args)
    after = _snapshot(tmp_path)
    _same_except(before, after, lambda rel: rel == f"R/{MANIFEST_NAME}")
    assert {"R/metrics.json", "R/report.md", "R/metrics.csv"} <= set(after)
    assert {"metrics.json", "report.md", "model.zip"} <= set(read_manifest(run)["files"])
    assert read_manifest(run)["tool"] == "train"


def test_eval_only_writes_a_new_directory(tiny_run, tmp_path):
    r = _ok("--eval-only", tiny_run / "model.zip", "--out", tmp_path, "--eval-seeds", "0,1",
            "--scenarios", "roughness")
    out = tmp_path / "eval_run_model"
    assert read_manifest(out)["tool"] == "benchmark"
    meta = json.loads((out / "metrics.json").read_text())["meta"]
    # seed 0 trained this agent: the report must not call the evaluation seeds held out
    assert meta["training_seeds"] == [0] and meta["seeds_disjoint_from_training"] is False
    assert meta["seeds_overlapping_training"] == [0]
    report = (out / "report.md").read_text()
    assert "disjoint from the training seeds" not in report and "training seeds" in report
    assert "were training seeds too" in r.stderr


def test_eval_only_without_vecnormalize_is_a_clean_error(tiny_run, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    for f in ("model.zip", "run.json", "config.yml"):
        shutil.copy(tiny_run / f, bare / f)
    before = _snapshot(tmp_path)
    r = _cli("--eval-only", bare / "model.zip", "--out", tmp_path / "out", "--eval-seeds", 1,
             "--scenarios", "roughness")
    _refused(r, "vecnormalize.pkl", "missing", "--without-normalization")
    assert _snapshot(tmp_path) == before and not (tmp_path / "out").exists()
    _ok("--eval-only", bare / "model.zip", "--out", tmp_path / "out", "--eval-seeds", 1, "--scenarios", "roughness",
        "--without-normalization")
    assert (tmp_path / "out" / "eval_bare_model" / "metrics.json").is_file()


def test_final_benchmark_states_the_seed_facts(tmp_path):
    conf = _tiny(tmp_path / "tiny.yml", eval_freq=0, checkpoint_freq=0)
    _ok("--timesteps", 60, "--seed", 1, "--config", conf, "--out", tmp_path, "--name", "r", "--eval-seeds", "1,1000000",
        "--scenarios", "roughness")
    meta = json.loads((tmp_path / "r" / "metrics.json").read_text())["meta"]
    assert meta["seeds"] == [1, 1_000_000] and meta["training_seeds"] == [1]
    assert meta["seeds_disjoint_from_training"] is False and meta["seeds_overlapping_training"] == [1]
    assert "disjoint from the training seeds" not in (tmp_path / "r" / "report.md").read_text()


def test_second_writer_fails_fast_naming_the_first(tiny_run, tmp_path):
    run = _copy(tiny_run, tmp_path / "R")
    with OutputDir(run, "train", command="the first writer (test)", resume=True):  # the run, continued
        before = _snapshot(tmp_path)
        t0 = time.monotonic()
        r = _cli("--resume", run, "--timesteps", 300, "--no-benchmark")
        _refused(r, "is being written by", "the first writer (test)")
        assert time.monotonic() - t0 < 60
        r = _cli("--eval-only", run / "model.zip", "--out", tmp_path, "--name", "R", "--overwrite",
                 "--eval-seeds", 1, "--scenarios", "roughness")
        _refused(r, "is being written by", "the first writer (test)")
        assert _snapshot(tmp_path) == before


BAD_VALUES = [
    ("sac", "batch_size", -3, "an integer >= 1"),
    ("sac", "learning_rate", "fast", "a number > 0 or 'lin_<number > 0>'"),
    ("sac", "buffer_size", 0, "an integer >= 1"),
    ("sac", "gamma", 1.5, "a number in (0, 1]"),
    ("sac", "tau", 0, "a number in (0, 1]"),
    ("sac", "learning_starts", -1, "an integer >= 0"),
    ("sac", "train_freq", [1, "epoch"], "'step' | 'episode'"),
    ("sac", "gradient_steps", 0, "an integer >= 1 and <= 10000 or -1"),
    ("sac", "ent_coef", "aut", "'auto'"),
    ("sac", "policy_kwargs", "dict(net_arch=[64, -1])", "net_arch: expected a list of layer sizes >= 1"),
    ("ppo", "n_steps", 0, "an integer >= 1"),
    ("ppo", "n_epochs", 2.5, "an integer >= 1"),
    ("ppo", "batch_size", 1, "an integer >= 2"),
    ("ppo", "ent_coef", -0.1, "a number >= 0"),
    ("ppo", "gae_lambda", 2, "a number in [0, 1]"),
    ("td3", "policy_delay", 0, "an integer >= 1"),
    ("sac", "eval_scenarios", ["nope"], "scenario names"),
    ("sac", "noise_std", -1, "> 0"),
]


@pytest.mark.parametrize("algo,key,value,expected", BAD_VALUES, ids=[f"{a}-{k}" for a, k, _, _ in BAD_VALUES])
def test_bad_config_value_is_refused_before_anything_is_created(algo, key, value, expected, tmp_path, capsys):
    from agents.train import main

    user = tmp_path / "user.yml"
    user.write_text(yaml.safe_dump({key: value}))
    out = tmp_path / "runs"
    with pytest.raises(SystemExit) as e:
        main(["--algo", algo, "--config", str(user), "--out", str(out), "--no-progress"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert f"train.py: error: {user}: {key}" in err, err  # the user's file, the key
    shown = "[64, -1]" if key == "policy_kwargs" else repr(value)  # policy_kwargs: the parsed value
    assert expected in err and shown in err, err  # the accepted range, the value
    assert not out.exists()


def test_batch_size_and_learning_rate_from_the_command_line(tmp_path):
    """The two measured cases end to end: rc 2, no traceback, no directory, the user's file named."""
    for key, value in (("batch_size", -3), ("learning_rate", "fast")):
        user = _tiny(tmp_path / f"{key}.yml", **{key: value})
        r = _cli("--timesteps", 300, "--config", user, "--out", tmp_path / "runs", "--name", "x")
        _refused(r, f"{user}: {key}: expected")
        assert "config.yml" not in r.stderr  # not the run's copy
        assert not (tmp_path / "runs").exists()
    # the next run is not sent to x_2 by the leftovers of a failed one
    r = _ok("--timesteps", 60, "--config", _tiny(tmp_path / "ok.yml", eval_freq=0), "--out", tmp_path / "runs",
            "--name", "x", "--no-benchmark")
    assert "_2" not in r.stderr and (tmp_path / "runs" / "x" / "model.zip").is_file()


def test_a_default_file_value_names_the_default_file(tmp_path, monkeypatch):
    bad = tmp_path / "sac.yml"
    bad.write_text(yaml.safe_dump({POD: {"batch_size": 0}}))
    monkeypatch.setattr(cfg, "HYPERPARAMS_DIR", tmp_path)
    with pytest.raises(ValueError, match=r"^agents/hyperparams/sac\.yml: batch_size: expected an integer >= 1"):
        cfg.load_hyperparams("sac", POD)
    with pytest.raises(ValueError, match=r"^--timesteps: n_timesteps"):
        cfg.load_hyperparams("sac", POD, None, {"n_timesteps": 0, "batch_size": 8}, {"n_timesteps": "--timesteps"})


def test_numeric_strings_of_yaml_are_numbers():
    hp = cfg.load_hyperparams("sac", POD, {"learning_rate": "3e-4", "n_timesteps": "1e5", "buffer_size": 1e4})
    assert hp["learning_rate"] == pytest.approx(3e-4) and hp["n_timesteps"] == 100_000 and hp["buffer_size"] == 10_000


def test_unknown_env_kwargs_give_the_envs_message(tmp_path):
    r = _cli("--env-kwargs", '{"bogus_arg": 1}', "--out", tmp_path / "runs")
    _refused(r, "unknown argument(s) ['bogus_arg']", "--env-kwargs")
    assert "was raised from the environment creator" not in r.stderr
    r = _cli("--env-kwargs", "[1, 2]", "--out", tmp_path / "runs")
    _refused(r, "--env-kwargs: expected a JSON object")
    assert not (tmp_path / "runs").exists()


def test_bad_flags(tmp_path, capsys):
    from agents.train import main

    for argv, needle in ((["--name", "../escape"], "--name"), (["--device", "nonsense"], "--device"),
                         (["--overwrite"], "--overwrite applies to --eval-only"),
                         (["--without-normalization"], "--without-normalization applies to --eval-only"),
                         (["--seed", "-1"], "--seed")):
        with pytest.raises(SystemExit) as e:
            main([*argv, "--out", str(tmp_path / "runs")])
        assert e.value.code == 2, argv
        assert needle in capsys.readouterr().err, argv
    assert not (tmp_path / "runs").exists()


def test_new_run_beside_foreign_files_takes_the_next_name(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "thesis.txt").write_text("mine")
    before = _snapshot(tmp_path)
    r = _ok("--timesteps", 60, "--config", _tiny(tmp_path / "t.yml", eval_freq=0), "--out", tmp_path,
            "--name", "x", "--no-benchmark")
    assert f"writing this run to {tmp_path / 'x_2'}" in r.stderr and "--resume" not in r.stderr
    _same_except(before, _snapshot(tmp_path), lambda rel: False)
    assert read_manifest(tmp_path / "x_2")["tool"] == "train"


def test_help_shows_every_flag_in_groups():
    r = subprocess.run([sys.executable, "train.py", "--help"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    text = " ".join(r.stdout.split())
    for group in ("one run:", "output:", "benchmark:", "a sweep:"):
        assert group in r.stdout, group
    for flag in ("--seeds", "--backend", "--address", "--num-cpus", "--cpus-per-trial", "--max-retries",
                 "--trial-timeout", "--algo", "sac,ppo", "--resume", "--eval-only", "--overwrite",
                 "--without-normalization", "--env-kwargs", "SIGTERM"):
        assert flag in text, flag
    assert " ".join(HELP_TEXT.split()) in text




# ------------------------------------------------------------------ issue 25: devices, booleans, ceilings, seeds


def test_a_device_torch_cannot_use_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    import torch

    from agents.train import main
    from agents.train.cli import check_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    for device in ("cuda", "cuda:0"):
        with pytest.raises(SystemExit) as e:
            main(["--device", device, "--out", str(tmp_path / "runs"), "--no-progress"])
        assert e.value.code == 2
        err = capsys.readouterr().err
        want = f"train.py: error: --device: {device!r} asked for, but torch sees no CUDA GPU here (available: cpu"
        assert want in err, err
    with pytest.raises(SystemExit):
        main(["--device", "meta", "--out", str(tmp_path / "runs")])
    assert "--device: expected auto, cpu, cuda, cuda:N or mps, got 'meta'" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()
    assert check_device("auto") == "cpu" and check_device("cpu") == "cpu"


@pytest.mark.parametrize("key", ["n_timesteps", "n_envs", "learning_rate", "batch_size", "gamma", "eval_freq",
                                 "eval_seeds", "benchmark_seeds", "checkpoint_freq", "residual_scale", "buffer_size",
                                 "frame_stack", "noise_std", "tau", "learning_starts", "gradient_steps"])
@pytest.mark.parametrize("value", [True, False])
def test_booleans_are_not_numbers(key, value):
    with pytest.raises(ValueError, match=rf"^user\.yml: {key}: expected .*, got {value}$"):
        cfg.validate_hyperparams("sac", {key: value}, "user.yml")


@pytest.mark.parametrize("algo,key,value,message", [
    ("sac", "n_envs", 4097, "n_envs: expected an integer >= 1 and <= 4096, got 4097"),
    ("sac", "n_timesteps", 10**11, "n_timesteps: expected an integer >= 1 and <= 10000000000, got 100000000000"),
    ("sac", "buffer_size", "1e8", "buffer_size: expected an integer >= 1 and <= 10000000, got '1e8'"),
    ("sac", "batch_size", 2**21, "batch_size: expected an integer >= 1 and <= 1000000, got 2097152"),
    ("sac", "eval_seeds", 10**6, "eval_seeds: expected a count >= 1 and <= 10000"),
    ("sac", "benchmark_seeds", [2**40], "benchmark_seeds: expected a count >= 1 and <= 10000"),
    ("ppo", "n_steps", 10**6 + 1, "n_steps: expected an integer >= 1 and <= 1000000, got 1000001"),
    ("sac", "env_kwargs", {"max_episode_steps": True},
     "env_kwargs.max_episode_steps: expected an integer >= 1 and <= 10000000 (the time limit gym.make sets), got True"),
    ("sac", "policy_kwargs", "dict(net_arch=[10**9])", "policy_kwargs: refused"),
    ("sac", "policy_kwargs", "dict(net_arch=[1000000])",
     "policy_kwargs: net_arch: expected a list of layer sizes >= 1 and <= 4096"),
    ("sac", "policy_kwargs", "dict(n_critics=100000)", "policy_kwargs: n_critics: expected an integer >= 1 and <= 16"),
])
def test_sizes_have_ceilings(algo, key, value, message):
    with pytest.raises(ValueError) as e:
        cfg.validate_hyperparams(algo, {key: value}, "user.yml")
    assert str(e.value).startswith(f"user.yml: {message}"), str(e.value)


def test_eval_seeds_say_whether_a_number_is_a_count_or_a_seed():
    import argparse

    from agents.train.cli import parse_seeds

    one = parse_seeds("1000000")
    assert one == [1_000_000] and one.how == "one seed"
    assert "--eval-seeds 1000000: read as the one seed 1000000" in one.describe()
    three = parse_seeds("3")
    assert three == [1_000_000, 1_000_001, 1_000_002] and "read as a count: 3 seeds" in three.describe()
    for text, needle in (("10001", "a count of at most 10000 seeds"), ("0-4294967296", "at most 10000 seeds"),
                         ("3,-2", "seeds in [0, 4294967295]"), ("4294967296", "a seed <= 4294967295"),
                         ("true", "expected N")):
        with pytest.raises(argparse.ArgumentTypeError, match=re.escape(needle)):
            parse_seeds(text)


def test_eval_seeds_one_seed_is_printed(tmp_path):
    r = _ok("--timesteps", 60, "--config", _tiny(tmp_path / "t.yml", eval_freq=0), "--out", tmp_path / "runs",
            "--eval-seeds", 1000000, "--scenarios", "roughness", "--name", "s")
    assert "--eval-seeds 1000000: read as the one seed 1000000" in r.stdout


def test_hostile_flags_and_files_are_one_line_errors(tmp_path, capsys):
    from agents.train import main

    (tmp_path / "adir").mkdir()
    big = tmp_path / "big.yml"
    big.write_text("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefg", "bcdefgh")))
    for argv, needle in ((["--timesteps", "1e400"], "argument --timesteps: expected a positive integer, got '1e400'"),
                         (["--timesteps", "2.5e0"], "argument --timesteps: expected a positive integer"),
                         (["--timesteps", "1e11"], "--timesteps: n_timesteps: expected an integer >= 1 and <= "),
                         (["--n-envs", "5000"], "--n-envs: n_envs: expected an integer >= 1 and <= 4096"),
                         (["--threads", "100000"], "argument --threads: expected at most 1024 threads"),
                         (["--config", str(tmp_path / "adir")], "expected a YAML config file, got a directory"),
                         (["--config", "/dev/zero"], "got a special file"),
                         (["--config", str(big)], "expected at most 100000 values"),
                         (["--env-kwargs", "[" * 100_000], "--env-kwargs: expected a JSON object"),
                         (["--env-kwargs", '{"max_episode_steps": true}'],
                          "--env-kwargs: env_kwargs.max_episode_steps"),
                         (["--name", "x" * 300], "--name: expected a directory name of at most 200 bytes"),
                         (["--eval-seeds", "0-99999999999"], "argument --eval-seeds: expected at most 10000 seeds")):
        with pytest.raises(SystemExit) as e:
            main(["--algo", "sac", *argv, "--out", str(tmp_path / "runs"), "--no-progress"])
        assert e.value.code == 2, argv
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, (argv, err)
    assert not (tmp_path / "runs").exists()


def test_env_kwargs_that_are_no_numbers_reach_the_envs_own_check(tmp_path):
    from agents.train.envs import complete_env_kwargs

    for bad in (float("nan"), float("inf"), "x", True, [1], -1.0, 1e308):
        kw = complete_env_kwargs({"episode_s": bad})
        assert "max_episode_steps" not in kw or bad == 1e308 and kw["max_episode_steps"] >= 1
    assert complete_env_kwargs({"episode_s": 0.5}) == {"episode_s": 0.5, "max_episode_steps": 100}
