"""Sweeps on Ray and on a local process pool (agents.sweep), and the parallel benchmark backends.

Everything runs for real on a local Ray instance of 2 CPUs (nothing mocked), with
tiny budgets: 200 SAC steps on 0.5 s episodes, one scenario, two evaluation seeds.
The module is skipped where Ray is not installed (the ``distributed`` extra).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ray = pytest.importorskip("ray")

import hyperloop_env  # noqa: E402,F401  (registers the ids)
from agents import sweep  # noqa: E402
from hyperloop_env import benchmark  # noqa: E402

#: every test here runs train.py processes or Ray
pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[2]
SHORT = {"episode_s": 0.5, "max_episode_steps": 100}
SEEDS = ["--seeds", "0-1"]


@pytest.fixture(scope="module")
def ray_local():
    ray.init(num_cpus=2, include_dashboard=False, ignore_reinit_error=True, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("config") / "tiny.yml"
    path.write_text(yaml.safe_dump({
        "env_kwargs": dict(SHORT), "eval_freq": 100, "eval_seeds": 1, "checkpoint_freq": 0,
        "learning_starts": 50, "batch_size": 64, "buffer_size": 5000, "policy_kwargs": "dict(net_arch=[32, 32])",
        # the cheap baselines only: the OSQP MPC, LQG and the preview LQR add minutes to each trial here
        "benchmark_baselines": ["passive", "lead", "lead_pd", "skyhook", "lqr"],
    }))
    return path


def _sweep_argv(out: Path, name: str, backend: str, config: Path, *extra) -> list[str]:
    return ["--algo", "sac", *SEEDS, "--backend", backend, "--timesteps", "200", "--config", str(config),
            "--eval-seeds", "2", "--scenarios", "roughness", "--out", str(out), "--name", name, *map(str, extra)]


def _run_sweep(capsys, *argv) -> tuple[int, str]:
    rc = sweep.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out + out.err


def _rows(run_dir: Path) -> list[dict]:
    return json.loads((run_dir / "metrics.json").read_text())["rows"]


def _close(a, b, rel=1e-9) -> bool:
    """Equal up to last-bit float differences. Controller design (LAPACK in python-control's
    dlqr) and torch run with different BLAS/OpenMP thread counts in the driver and in the
    workers, which can change the last bits of a result; the episodes are the same."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y, rel) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=rel, abs_tol=1e-300)
    return a == b


def _trials(sweep_dir: Path) -> dict:
    return {t["name"]: t for t in json.loads((sweep_dir / "sweep.json").read_text())["trials"]}


@pytest.fixture(scope="module")
def ray_sweep(ray_local, tiny_config, tmp_path_factory):
    out = tmp_path_factory.mktemp("ray_sweep")
    argv = _sweep_argv(out, "s", "ray", tiny_config)
    t0 = time.perf_counter()
    rc = sweep.main(argv)
    assert rc == 0
    return out / "s", argv, time.perf_counter() - t0


# --------------------------------------------------------------------------- command line


def test_train_py_dispatch_recognises_a_sweep():
    assert sweep.is_sweep_argv(["--algo", "sac,ppo"]) and sweep.is_sweep_argv(["--algo=sac,ppo"])
    assert sweep.is_sweep_argv(["--seeds", "0-9"]) and sweep.is_sweep_argv(["--backend=ray"])
    assert not sweep.is_sweep_argv(["--algo", "sac", "--seed", "3", "--timesteps", "100"])
    assert not sweep.is_sweep_argv([])


def test_sweep_cli_errors(tmp_path, capsys):
    for argv, needle in ((["--algo", "sac,dqn"], "dqn"), (["--seeds", "3-x"], "3-x"), (["--seed", "3"], "--seed"),
                         (["--scenarios", "nope"], "nope"), (["--env", "hyperloop_env/Nope-v0"], "Nope-v0")):
        with pytest.raises(SystemExit) as e:
            sweep.main([*argv, "--out", str(tmp_path)])
        assert e.value.code == 2, argv
        assert needle in capsys.readouterr().err, argv
    bad = tmp_path / "bad.yml"
    bad.write_text(yaml.safe_dump({"gradient_stepz": 2}))
    with pytest.raises(SystemExit):
        sweep.main(["--config", str(bad), "--out", str(tmp_path)])
    assert "gradient_stepz" in capsys.readouterr().err
    assert not list(tmp_path.glob("*/runs"))  # nothing started


def test_sweep_flags_have_ceilings_and_say_the_device(tmp_path, capsys, monkeypatch):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    t0 = time.monotonic()
    for argv, needle in ((["--seeds", "0-1000000000000"], "expected at most 1000 training seeds"),
                         (["--seeds", "1001"], "expected a count of at most 1000 training seeds"),
                         (["--seeds", "5,-1"], "training seeds must be in [0, 1000000)"),
                         (["--max-retries", "1000"], "expected an integer >= 0 and <= 100"),
                         (["--threads", "100000"], "expected an integer >= 1 and <= 1024"),
                         (["--num-cpus", str(10 * (os.cpu_count() or 1))], "--num-cpus: expected at most"),
                         (["--name", "../up"], "--name: expected a plain directory name"),
                         (["--device", "cuda"], "--device: 'cuda' asked for, but torch sees no CUDA GPU")):
        with pytest.raises(SystemExit) as e:
            sweep.main(["--algo", "sac", *argv, "--out", str(tmp_path)])
        assert e.value.code == 2, argv
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err, (argv, err)
    assert time.monotonic() - t0 < 60  # no list of a trillion seeds was built
    assert not list(tmp_path.iterdir())  # nothing written


# --------------------------------------------------------------------------- Ray sweep


def test_ray_sweep_completes_and_aggregates(ray_sweep):
    sweep_dir, _, _ = ray_sweep
    data = json.loads((sweep_dir / "sweep.json").read_text())
    assert {t["name"]: t["status"] for t in data["trials"]} == {"sac_seed0": "done", "sac_seed1": "done"}
    for t in data["trials"]:
        assert (sweep_dir / t["run_dir"] / "done.json").is_file() and (sweep_dir / t["run_dir"] / "model.zip").is_file()
    e = data["summary"]["sac"]["roughness"]
    assert e["n_seeds"] == 2 and e["seeds"] == [0, 1]
    wk = e["wk_rms_m_s2"]
    assert len(wk["values"]) == 2 and wk["values"][0] != wk["values"][1]  # different training seeds
    assert wk["mean"] == pytest.approx(sum(wk["values"]) / 2) and wk["ci95"] > 0 and wk["iqm"] > 0
    # each run's value is its mean over the two evaluation seeds
    rows = [r for r in _rows(sweep_dir / "runs" / "sac_seed0") if r["controller"] == "sac"]
    assert len(rows) == 2 and wk["values"][0] == pytest.approx(sum(r["wk_rms_m_s2"] for r in rows) / 2)
    assert "wk_rms_relative" in e["vs_lead_pd"]
    assert {"passive", "lead", "lead_pd", "skyhook", "lqr"} <= set(data["baselines"])
    assert data["baselines"]["lqr"]["roughness"]["n_episodes"] == 2
    assert data["meta"]["evaluation"]["seeds"] == [1_000_000, 1_000_001]
    curve = data["curves"]["eval/wk_rms_m_s2"]["sac"]
    assert curve["steps"] == [100, 200] and curve["n"] == 2
    assert set(data["curve_baselines"]["eval/wk_rms_m_s2"]) >= {"passive", "lead_pd"}
    report = (sweep_dir / "report.md").read_text()
    assert "| **sac** | 2 seeds |" in report and "| lead_pd | 2 episodes |" in report
    for fig in ("final_wk_rms.png", "learning_eval_wk_rms_m_s2.png", "learning_eval_mean_reward.png"):
        assert (sweep_dir / "figures" / fig).stat().st_size > 5_000, fig
        assert f"figures/{fig}" in report
    assert not list(sweep_dir.glob(".report-*")) and not list(sweep_dir.glob(".figures.old-*"))


def test_rerun_skips_complete_runs(ray_sweep, capsys):
    sweep_dir, argv, first_s = ray_sweep
    before = {p: p.stat().st_mtime_ns for p in (sweep_dir / "runs").glob("*/model.zip")}
    t0 = time.perf_counter()
    rc, out = _run_sweep(capsys, *argv)
    elapsed = time.perf_counter() - t0
    assert rc == 0
    assert "skipping 2 complete run(s): sac_seed0, sac_seed1" in out and "running" not in out
    assert {p: p.stat().st_mtime_ns for p in before} == before
    assert elapsed < first_s
    assert {t["status"] for t in _trials(sweep_dir).values()} == {"skipped"}
    assert (sweep_dir / "logs" / "sac_seed0.log").read_text().count("=== attempt") == 1
    # other training arguments under the same name are refused rather than mixed in
    with pytest.raises(SystemExit):
        sweep.main([*argv, "--n-envs", "2"])
    assert "other training arguments" in capsys.readouterr().err


# --------------------------------------------------------------------------- faults, local backend


@pytest.fixture(scope="module")
def local_sweep_with_failure(tiny_config, tmp_path_factory):
    out = tmp_path_factory.mktemp("local_sweep")
    argv = _sweep_argv(out, "s", "local", tiny_config, "--max-retries", 1)
    os.environ[sweep.FAIL_ENV] = "sac:1"  # seed 1 fails on every attempt
    try:
        rc = sweep.main(argv)
    finally:
        del os.environ[sweep.FAIL_ENV]
    return out / "s", argv, rc


def test_failed_trial_is_retried_then_reported(local_sweep_with_failure):
    sweep_dir, _, rc = local_sweep_with_failure
    assert rc == 1
    trials = _trials(sweep_dir)
    assert trials["sac_seed0"]["status"] == "done" and trials["sac_seed0"]["attempts"] == 1
    bad = trials["sac_seed1"]
    assert bad["status"] == "failed" and bad["attempts"] == 2 and len(bad["errors"]) == 2
    assert all("HYPERLOOP_SWEEP_FAIL" in err for err in bad["errors"])  # the trial's own traceback, carried back
    assert (sweep_dir / "logs" / "sac_seed1.log").read_text().count("=== attempt") == 2
    assert not (sweep_dir / "runs" / "sac_seed1" / "done.json").exists()
    data = json.loads((sweep_dir / "sweep.json").read_text())
    assert data["summary"]["sac"]["roughness"]["n_seeds"] == 1 and data["meta"]["n_failed"] == 1
    assert "1 trial(s) failed" in (sweep_dir / "report.md").read_text()


def test_local_and_ray_backends_give_identical_runs(ray_sweep, local_sweep_with_failure):
    ray_dir, local_dir = ray_sweep[0], local_sweep_with_failure[0]
    assert _rows(local_dir / "runs" / "sac_seed0") == _rows(ray_dir / "runs" / "sac_seed0")
    csv = "evaluations.csv"
    strip = lambda p: [line.rsplit(",", 1)[0] for line in p.read_text().splitlines()]  # noqa: E731 (drop wall_time)
    assert strip(local_dir / "runs" / "sac_seed0" / csv) == strip(ray_dir / "runs" / "sac_seed0" / csv)


def test_rerun_retries_only_the_failed_trial_and_clears_its_partial_dir(ray_sweep, local_sweep_with_failure,
                                                                        capsys, monkeypatch):
    sweep_dir, argv, _ = local_sweep_with_failure
    partial = sweep_dir / "runs" / "sac_seed1"
    partial.mkdir(parents=True, exist_ok=True)
    (partial / "run.json").write_text("{}")  # as an interrupted attempt leaves it
    monkeypatch.setenv(sweep.FAIL_ENV, "sac:1:1")  # the first attempt fails, the retry succeeds
    rc, out = _run_sweep(capsys, *argv)
    assert rc == 0, out
    assert "skipping 1 complete run(s): sac_seed0" in out and "attempt 1 failed" in out
    t = _trials(sweep_dir)
    assert t["sac_seed0"]["status"] == "skipped"
    assert t["sac_seed1"]["status"] == "done" and t["sac_seed1"]["attempts"] == 2
    assert [p.name.split(".")[0] for p in (sweep_dir / "failed").iterdir()] == ["sac_seed1"]
    assert _rows(sweep_dir / "runs" / "sac_seed1") == _rows(ray_sweep[0] / "runs" / "sac_seed1")
    # the same runs, so the same aggregate as the Ray sweep
    ours = json.loads((sweep_dir / "sweep.json").read_text())
    theirs = json.loads((ray_sweep[0] / "sweep.json").read_text())
    assert ours["summary"] == theirs["summary"] and ours["baselines"] == theirs["baselines"]
    assert ours["curves"] == theirs["curves"]


def test_interrupted_driver_keeps_finished_runs_and_stops_its_trainers(ray_sweep, tiny_config, tmp_path):
    # a sweep whose seed 0 is complete (copied from the Ray sweep), seed 1 a long run; Ctrl-C during seed 1
    name = "s"
    from hyperloop_env.utils.outdir import OutputDir

    with OutputDir(tmp_path / name, "sweep") as od:  # a sweep refuses a directory it did not write
        od.stage(lambda d: shutil.copytree(ray_sweep[0] / "runs" / "sac_seed0", d / "runs" / "sac_seed0"))
    argv = _sweep_argv(tmp_path, name, "local", tiny_config)
    argv[argv.index("--timesteps") + 1] = "100000"
    # SIGINT back to its default in the driver: a shell's background job (``cmd &``) ignores it, and a Python
    # started ignoring SIGINT keeps ignoring it, as nohup intends; the test is what Ctrl-C does in a terminal
    proc = subprocess.Popen([sys.executable, "-m", "agents.sweep", *argv], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    log = tmp_path / name / "logs" / "sac_seed1.log"
    deadline = time.monotonic() + 90
    try:
        while not (log.is_file() and "training SAC" in log.read_text()):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the trial did not start within 90 s"
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (out, err)
    assert "run the same command again to continue" in err
    assert (tmp_path / name / "runs" / "sac_seed0" / "done.json").is_file()
    assert not (tmp_path / name / "runs" / "sac_seed1" / "done.json").exists()
    time.sleep(1)
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(tmp_path / name / "runs") not in ps, "a trainer outlived the interrupted sweep"


def test_sigtermed_driver_stops_its_trainers_and_the_rerun_resumes_the_checkpoint(tiny_config, tmp_path):
    """A SIGTERM to the driver (a scheduler, ``kill``) stops the pool and its trainer, each trainer with a
    checkpoint; the same command then continues the partial run from that checkpoint (not from scratch, nothing
    moved to failed/), and the run it finishes is the uninterrupted run's: the same in-training evaluations."""
    cfg = yaml.safe_load(tiny_config.read_text())
    cfg.update(checkpoint_freq=200, eval_freq=400)
    config = tmp_path / "ckpt.yml"
    config.write_text(yaml.safe_dump(cfg))

    def argv(name):
        return ["--algo", "sac", "--seeds", "1", "--backend", "local", "--num-cpus", "1", "--timesteps", "1000",
                "--config", str(config), "--no-benchmark", "--out", str(tmp_path), "--name", name]

    assert sweep.main(argv("whole")) == 0  # the uninterrupted run
    proc = subprocess.Popen([sys.executable, "-m", "agents.sweep", *argv("cut")], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    ck = tmp_path / "cut" / "runs" / "sac_seed0" / "checkpoints"
    deadline = time.monotonic() + 120
    try:
        while not (ck.is_dir() and list(ck.glob("*.complete"))):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)  # to the driver only, not its process group
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (out, err)
    time.sleep(1)
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(tmp_path / "cut") not in ps, "a pool process or trainer outlived the SIGTERMed driver"
    run = tmp_path / "cut" / "runs" / "sac_seed0"
    assert not (run / "done.json").exists() and list(ck.glob("*.complete"))

    assert sweep.main(argv("cut")) == 0
    log = (tmp_path / "cut" / "logs" / "sac_seed0.log").read_text()
    assert "=== resuming from the checkpoint at " in log and "--resume" in log
    assert not (tmp_path / "cut" / "failed").exists()
    strip = lambda p: [line.rsplit(",", 1)[0] for line in p.read_text().splitlines()]  # noqa: E731 (drop wall_time)
    whole = tmp_path / "whole" / "runs" / "sac_seed0"
    assert strip(run / "evaluations.csv") == strip(whole / "evaluations.csv")


def test_which_partial_runs_resume_and_which_start_again(tiny_config, tmp_path, capsys):
    """A partial run resumes only if it is the same run with a whole checkpoint, and not from a checkpoint an
    earlier attempt failed to continue from (an interrupted attempt does not count); a partial run whose
    recorded hyperparameters are not what the trial's arguments give now (an edited config) is moved to
    failed/ and its trial starts from step 0."""
    from agents.sweep.trial import resumable_checkpoint

    cfg = yaml.safe_load(tiny_config.read_text())
    cfg.update(checkpoint_freq=100)
    config = tmp_path / "c.yml"
    config.write_text(yaml.safe_dump(cfg))
    argv = ["--algo", "sac", "--seeds", "1", "--backend", "local", "--num-cpus", "1", "--timesteps", "200",
            "--config", str(config), "--no-benchmark", "--out", str(tmp_path), "--name", "s"]
    assert sweep.main(argv) == 0
    sweep_dir = tmp_path / "s"
    run = sweep_dir / "runs" / "sac_seed0"
    (run / "done.json").unlink()  # as if the driver had died before writing it
    args = json.loads((sweep_dir / "sweep_args.json").read_text())["train_args"]
    spec = sweep.TrialSpec("sac", 0, str(sweep_dir), tuple(args))
    log = sweep_dir / "logs" / "sac_seed0.log"
    assert resumable_checkpoint(spec, log).steps == 200
    with log.open("a") as f:  # an attempt that resumed from 200 and was interrupted: try it again
        f.write("=== attempt 2 of sac_seed0\n=== resuming from the checkpoint at 200 steps\n=== ended: status 130\n")
    assert resumable_checkpoint(spec, log).steps == 200
    with log.open("a") as f:  # one that resumed from 200 and failed: do not try that again
        f.write("=== attempt 3 of sac_seed0\n=== resuming from the checkpoint at 200 steps\n=== ended: status 1\n")
    assert resumable_checkpoint(spec, log) is None
    log.write_text("")
    other = sweep_dir / "runs" / "sac_seed1"
    shutil.copytree(run, other)  # another seed's trial finds this run: not its own
    assert resumable_checkpoint(sweep.TrialSpec("sac", 1, str(sweep_dir), tuple(args)), log) is None
    shutil.rmtree(other)
    marker = next((run / "checkpoints").glob("*200_steps.complete"))
    saved = marker.read_bytes()
    marker.unlink()  # the newest checkpoint not whole, and the one before has no replay buffer (SAC: only the
    assert resumable_checkpoint(spec, log) is None  # newest keeps one), so no resume would be exact
    marker.write_bytes(saved)

    cfg["learning_rate"] = 1e-3  # the config edited: a new run, from scratch
    config.write_text(yaml.safe_dump(cfg))
    assert resumable_checkpoint(spec, log) is None
    rc, out = _run_sweep(capsys, *argv)
    assert rc == 0, out
    assert [p.name.split(".")[0] for p in (sweep_dir / "failed").iterdir()] == ["sac_seed0"]
    assert "=== resuming" not in log.read_text()
    assert yaml.safe_load((run / "config.yml").read_text())[hyperloop_env.POD_ID]["learning_rate"] == 1e-3


def test_a_killed_driver_takes_its_pool_and_trainers_with_it(tiny_config, tmp_path):
    """kill -9 of the driver: no clean-up runs in it, yet its pool process and the trainer go (PR_SET_PDEATHSIG)."""
    argv = ["--algo", "sac", "--seeds", "1", "--backend", "local", "--num-cpus", "1", "--timesteps", "100000",
            "--config", str(tiny_config), "--no-benchmark", "--out", str(tmp_path), "--name", "k"]
    proc = subprocess.Popen([sys.executable, "-m", "agents.sweep", *argv], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    log = tmp_path / "k" / "logs" / "sac_seed0.log"
    deadline = time.monotonic() + 120

    def descendants(pid):
        ps = subprocess.run(["ps", "-eo", "pid=,ppid="], capture_output=True, text=True).stdout.split()
        children = {}
        for child, parent in zip(ps[::2], ps[1::2]):
            children.setdefault(int(parent), []).append(int(child))
        out, todo = [], [pid]
        while todo:
            for c in children.get(todo.pop(), []):
                out.append(c)
                todo.append(c)
        return out

    try:
        while not (log.is_file() and "training SAC" in log.read_text()):
            assert proc.poll() is None
            assert time.monotonic() < deadline, "the trial did not start within 120 s"
            time.sleep(0.2)
        family = descendants(proc.pid)
        assert len(family) >= 2  # the pool process and its trainer (and the pool's resource tracker)
        proc.kill()
        proc.wait(timeout=30)
        deadline = time.monotonic() + 30
        while (alive := [p for p in family if os.path.exists(f"/proc/{p}") and
                         "Z" not in open(f"/proc/{p}/stat").read().split()[2]]) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not alive, f"processes {alive} outlived the killed driver"
    finally:
        if proc.poll() is None:
            proc.kill()


# --------------------------------------------------------------------------- benchmark backends


def test_benchmark_backends_give_the_same_rows_and_report(ray_local, tmp_path):
    policies = {"passive": "passive", "lqr": "lqr"}
    results = {}
    for backend in ("serial", "local", "ray"):
        results[backend] = benchmark.run_benchmark(policies, hyperloop_env.POD_ID, SHORT, ["roughness", "bump_5mm"],
                                                   [1_000_000, 1_000_001], tmp_path / backend, reference="passive",
                                                   progress=False, backend=backend, max_workers=2)
    for backend in ("local", "ray"):
        assert _close(results[backend]["rows"], results["serial"]["rows"]), backend
        assert _close(results[backend]["summary"], results["serial"]["summary"]), backend
        # the report rounds to 3 significant digits: the same text
        assert (tmp_path / backend / "report.md").read_text() == (tmp_path / "serial" / "report.md").read_text()
        for f in ("metrics.csv", "figures/time_roughness.png", "figures/psd_bump_5mm.png"):
            assert (tmp_path / backend / f).is_file(), (backend, f)


def test_benchmark_cli_ray_backend_with_a_trained_model(ray_local, ray_sweep, tmp_path):
    model = ray_sweep[0] / "runs" / "sac_seed0" / "model.zip"
    common = ["--controllers", "passive", "--model", f"sac={model}", "--env-kwargs", json.dumps(SHORT),
              "--scenarios", "roughness", "--seeds", "2", "--no-progress"]
    assert benchmark.main([*common, "--out", str(tmp_path / "serial")]) == 0
    assert benchmark.main([*common, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    rows = {k: json.loads((tmp_path / k / "metrics.json").read_text())["rows"] for k in ("serial", "ray")}
    assert _close(rows["ray"], rows["serial"]) and {r["controller"] for r in rows["ray"]} == {"sac", "passive"}
    # the sweep's own benchmark of that run saw the same episodes
    sac = [r for r in _rows(ray_sweep[0] / "runs" / "sac_seed0") if r["controller"] == "sac"]
    assert _close([r for r in rows["ray"] if r["controller"] == "sac"], sac)
