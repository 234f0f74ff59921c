"""Hyperparameter tuning of a protocol method with optuna, on training seeds and a validation subset.

``python -m agents.rl_protocol --stage tune --methods ppo_preview --trials 12 --tune-timesteps 1000000``

Each optuna trial is one ``train.py`` run of the method's config with the trial's sampled
hyperparameters (:data:`SEARCH_SPACES`) over it, for ``--tune-timesteps`` env steps, training
seed 0, on the method's training mixture (training seeds below 1,000,000, as every run). Its
in-training evaluations are on the protocol's curve conditions
(:data:`agents.rl_protocol.methods.CURVE_CONDITIONS`) but on the **validation seeds**
:data:`VALIDATION_SEEDS` (2,000,000 +): not the curves' seeds (1,000,000 +) and never the
suite's (3,000,000 + and 8,500,000 +), so neither the published curves nor the suite scores
are tuned on. Each evaluation is scored as the curves are (0 passive, 1 the best reference on
the same episodes; :mod:`agents.rl_protocol.curves`); the IQM over the 8 episodes is reported to
optuna as the trial's intermediate value, and the last one (at the run's end) is its objective
(maximised).
optuna's TPE sampler (seeded; a resumed study samples from the trials it holds, not necessarily
what an uninterrupted one would have) chooses the hyperparameters; its median pruner stops a trial whose
intermediate score is below the median of the finished trials at the same step (after
:data:`PRUNER_STARTUP` trials), which is what makes 12–20 trials affordable on two cores.

Written here rather than through rl-zoo3's ``--optimize``: the zoo builds its own envs and
evaluation callback, and the protocol's trials must train on the condition mixture with the
paired twin and be scored against the references, which only ``train.py`` and the curves do.

Resumable: the study lives in an optuna journal file (``WORK/tune/<method>/study.log``); a trial
that was running when the tuner was stopped is marked failed on the next start and its
directory left where it is; the study goes on until ``--trials`` trials have finished
(complete or pruned). Written on every finished trial, whole or not at all:
``OUT/tuning/<method>/trials.csv`` (one row per trial: state, value, steps, hyperparameters),
``best.yml`` (the best trial's full config, usable as ``train.py --config``) and
``search_space.json`` (the space, the budget and the seeds, as run).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..sweep.process import die_with_parent, sigterm_as_interrupt, stop
from .curves import anchors, read_curve, run_curve
from .methods import CURVE_CONDITIONS, METHODS

__all__ = ["SEARCH_SPACES", "VALIDATION_SEEDS", "PRUNER_STARTUP", "search_space", "sample_overrides", "tune",
           "trial_config"]

#: the validation episodes' seeds: disjoint from training (< 1,000,000), the curves (1,000,000 +) and the suites
VALIDATION_SEEDS = (2_000_000, 2_000_001)
#: finished trials before the median pruner may stop one
PRUNER_STARTUP = 4
#: random (startup) trials of the TPE sampler before it models the results
SAMPLER_STARTUP = 5

# The search spaces: (kind, choices or (low, high)); "log" is log-uniform. What the first protocol runs pointed at
# (docs/rl_protocol.md): the exploration noise (log_std_init), the update size and horizon, and whether the passive
# twin helps; the network width; for the sensors also a short history (frame_stack).
_PPO = {
    "log_std_init": ("float", (-3.0, -0.5)),
    "learning_rate": ("log", (5e-5, 1e-3)),
    "gamma": ("cat", (0.95, 0.98, 0.99, 0.995)),
    "gae_lambda": ("cat", (0.9, 0.95, 0.98)),
    "n_steps": ("cat", (32, 64, 128, 256)),
    "n_epochs": ("int", (3, 10)),
    "clip_range": ("cat", (0.1, 0.2, 0.3)),
    "ent_coef": ("log", (1e-7, 1e-2)),
    "width": ("cat", (64, 128, 256)),
    "paired_twin": ("cat", ("passive", "none")),
}
_OFF_POLICY = {
    "learning_rate": ("log", (1e-4, 1e-3)),
    "gamma": ("cat", (0.95, 0.98, 0.99)),
    "batch_size": ("cat", (256, 512, 1024)),
    "gradient_steps": ("cat", (1, 2, 4)),
    "tau": ("cat", (0.005, 0.01, 0.02)),
    "width": ("cat", (64, 128, 256)),
    "paired_twin": ("cat", ("passive", "none")),
}
_SAC = {**_OFF_POLICY, "ent_coef": ("cat", ("auto", "auto_0.1", "auto_0.01"))}
_TD3 = {**_OFF_POLICY, "noise_std": ("cat", (0.05, 0.1, 0.2))}
SEARCH_SPACES = {"ppo": _PPO, "sac": _SAC, "td3": _TD3}
_HISTORY = {"frame_stack": ("cat", (1, 2, 4))}


def search_space(method: str) -> dict:
    """The search space of a protocol method (its algorithm's, plus the history length on the sensors)."""
    m = METHODS[method]
    if m.name == "ppo_residual":
        raise ValueError("tune: ppo_residual is the shipped default, kept as it is (tune a pure method)")
    space = dict(SEARCH_SPACES[m.algo])
    if m.observation == "sensors":
        space.update(_HISTORY)
    return space


def sample_overrides(trial, space: dict) -> dict:
    """The trial's values of ``space`` (optuna's suggest calls)."""
    out = {}
    for name, (kind, arg) in space.items():
        if kind == "float":
            out[name] = trial.suggest_float(name, *arg)
        elif kind == "log":
            out[name] = trial.suggest_float(name, *arg, log=True)
        elif kind == "int":
            out[name] = trial.suggest_int(name, *arg)
        else:
            out[name] = trial.suggest_categorical(name, list(arg))
    return out


def trial_config(method: str, values: dict, timesteps: int | None = None, eval_freq: int | None = None) -> dict:
    """The method's config entry with ``values`` applied (a train.py config).

    With ``timesteps`` a tuning trial's: that many env steps, evaluated every ``eval_freq`` on the validation
    seeds. Without, the protocol's own run length and curve evaluations are kept (``best.yml``: a config a new
    protocol method can use as it is)."""
    from ..config import load_yaml

    m = METHODS[method]
    doc = load_yaml(m.config)
    (env_id, entry), = doc.items()
    hp = dict(entry)
    v = dict(values)
    width = v.pop("width", None)
    log_std = v.pop("log_std_init", None)
    if width is not None or log_std is not None:
        if m.algo == "ppo":
            w = width or 64
            hp["policy_kwargs"] = (f"dict(net_arch=dict(pi=[{w}, {w}], vf=[{w}, {w}]), "
                                   f"log_std_init={(log_std if log_std is not None else -1.0):.4g})")
        else:
            hp["policy_kwargs"] = f"dict(net_arch=[{width}, {width}])"
    twin = v.pop("paired_twin", None)
    if twin is not None:
        hp["paired_twin"] = None if twin == "none" else twin
    noise = v.pop("noise_std", None)
    if noise is not None:
        hp["noise_type"] = "normal"
        hp["noise_std"] = float(noise)
    hp.update(v)
    if timesteps is not None:
        hp["n_timesteps"] = int(timesteps)
        hp["eval_conditions"] = list(CURVE_CONDITIONS)
        hp["eval_seeds"] = [int(s) for s in VALIDATION_SEEDS]
        hp["eval_freq"] = int(eval_freq or max(int(timesteps) // 4, 1))
        hp["checkpoint_freq"] = int(timesteps)
    return {env_id: hp}


def _write_yaml(path: Path, doc: dict) -> None:
    import yaml

    from hyperloop_env.utils.io import atomic_write_text

    atomic_write_text(path, yaml.safe_dump(doc, sort_keys=False))


def _train(run_parent: Path, config: Path, algo: str, log_path: Path, on_eval) -> int:
    """``train.py`` in a fresh process (one torch thread); ``on_eval(curve)`` is called whenever its curve.csv
    grows and returns True to stop the run (pruned). Returns train.py's exit status (None-safe: -1 if stopped)."""
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONHASHSEED="0", MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(root), *filter(None, [env.get("PYTHONPATH")])]))
    argv = [sys.executable, str(root / "train.py"), "--algo", algo, "--config", str(config), "--seed", "0",
            "--out", str(run_parent), "--name", "run", "--no-benchmark", "--no-progress"]
    curve_path = run_parent / "run" / "curve.csv"
    seen = 0
    with open(log_path, "a") as log:
        proc = subprocess.Popen(argv, cwd=root, env=env, stdin=subprocess.DEVNULL, stdout=log,
                                stderr=subprocess.STDOUT, preexec_fn=die_with_parent)
        try:
            while True:
                try:
                    rc = proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    rc = None
                size = curve_path.stat().st_size if curve_path.is_file() else 0
                if size != seen:
                    seen = size
                    if on_eval(read_curve(curve_path)) and rc is None:
                        stop(proc, grace_s=60)  # train.py checkpoints at the end of its iteration
                        return -1
                if rc is not None:
                    return rc
        finally:
            stop(proc, grace_s=60)


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else v


def _write_trials(path: Path, study, space: dict) -> None:
    from hyperloop_env.utils.io import atomic_write_text

    cols = ["number", "state", "value", "last_step", "wall_s", *space]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for t in study.get_trials(deepcopy=False):
        steps = max(t.intermediate_values) if t.intermediate_values else ""
        wall = (t.datetime_complete - t.datetime_start).total_seconds() if t.datetime_complete and t.datetime_start \
            else ""
        w.writerow({"number": t.number, "state": t.state.name, "value": _fmt(t.value), "last_step": steps,
                    "wall_s": _fmt(wall), **{k: _fmt(t.params.get(k)) for k in space}})
    atomic_write_text(path, buf.getvalue())


def tune(method: str, work: Path, out: Path, trials: int, timesteps: int, eval_freq: int | None = None,
         seed: int = 0, evaluate=None) -> int:
    """Run (or resume) the optuna study of ``method`` until ``trials`` trials have finished. Returns 0, or 130 when
    interrupted. ``evaluate`` (tests) replaces the anchors' evaluator."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    from optuna.trial import TrialState

    from hyperloop_env.benchmark.suite import load_suite
    from hyperloop_env.utils.io import atomic_write_text

    m = METHODS[method]
    space = search_space(method)
    eval_freq = int(eval_freq or max(timesteps // 4, 1))
    tdir = Path(work) / "tune" / method
    odir = Path(out) / "tuning" / method
    tdir.mkdir(parents=True, exist_ok=True)
    odir.mkdir(parents=True, exist_ok=True)
    suite = load_suite("standard")
    conditions = [suite.condition(n) for n in CURVE_CONDITIONS]
    anchor_eps = anchors(Path(out) / "tuning", suite.env_id, conditions, VALIDATION_SEEDS, suite.zero,
                         suite.references, evaluate=evaluate)
    budget = {"method": method, "algo": m.algo, "base_config": Path(m.config).name if m.config else None, "trials": int(trials), "timesteps_per_trial": int(timesteps),
              "eval_freq": eval_freq, "training_seed": 0, "validation_conditions": list(CURVE_CONDITIONS),
              "validation_seeds": list(VALIDATION_SEEDS), "objective": "IQM score of the last evaluation (maximised)",
              "sampler": f"TPE (seed {seed}, {SAMPLER_STARTUP} random startup trials)",
              "pruner": f"median (after {PRUNER_STARTUP} finished trials, from the first evaluation)",
              "space": {k: {"kind": kind, "values": list(arg)} for k, (kind, arg) in space.items()}}
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(tdir / "study.log")))
    study = optuna.create_study(study_name=method, storage=storage, direction="maximize", load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=seed, n_startup_trials=SAMPLER_STARTUP),
                                pruner=optuna.pruners.MedianPruner(n_startup_trials=PRUNER_STARTUP,
                                                                   n_warmup_steps=0))
    # a study is one budget: reopened with another (trials of other lengths, another space) it would compare
    # unlike trials and prune on the wrong steps
    fixed = {"timesteps_per_trial": int(timesteps), "eval_freq": eval_freq, "sampler_seed": int(seed),
             "space": budget["space"]}
    held = study.user_attrs.get("budget")
    if held is None:
        study.set_user_attr("budget", fixed)
    elif held != fixed:
        diff = ", ".join(f"{k} {held.get(k)!r} there, {fixed[k]!r} now" for k in fixed if held.get(k) != fixed[k])
        raise ValueError(f"tune {method}: the study in {tdir} was run with another budget ({diff}); use another "
                         "--work, or the same --tune-timesteps")
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)  # the tuner stopped in the middle of it
        print(f"tune {method}: trial {t.number} was cut short by a stop: marked failed", flush=True)

    atomic_write_text(odir / "search_space.json", json.dumps(budget, indent=1))

    def finished():
        return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))

    names = [c.name for c in conditions]

    with sigterm_as_interrupt():  # a scheduler's SIGTERM: stop as Ctrl-C does (the trial is marked failed)
        return _loop(study, method, m, space, tdir, odir, trials, timesteps, eval_freq, anchor_eps, conditions,
                     suite, names, finished)


def _loop(study, method, m, space, tdir, odir, trials, timesteps, eval_freq, anchor_eps, conditions, suite, names,
          finished) -> int:
    from optuna.trial import TrialState

    while finished() < trials:
        trial = study.ask()
        values = sample_overrides(trial, space)
        run_parent = tdir / f"trial_{trial.number:03d}"
        run_parent.mkdir(parents=True, exist_ok=False)
        cfg_path = run_parent / "config.yml"
        _write_yaml(cfg_path, trial_config(method, values, timesteps, eval_freq))
        reported: dict[int, float] = {}

        def on_eval(curve):
            scored = run_curve(curve, anchor_eps, conditions, suite.zero, suite.references)
            for steps, row in sorted(scored.items()):
                if steps in reported:
                    continue
                from scipy.stats import trim_mean

                reported[steps] = float(trim_mean(np.asarray(row["scores"]), 0.25))
                trial.report(reported[steps], steps)
                if steps < timesteps and trial.should_prune():
                    return True
            return False

        t0 = time.perf_counter()
        print(f"tune {method}: trial {trial.number} ({finished()} of {trials} finished): "
              + ", ".join(f"{k}={_fmt(v)}" for k, v in values.items()), flush=True)
        try:
            rc = _train(run_parent, cfg_path, m.algo, run_parent / "train.log", on_eval)
        except KeyboardInterrupt:
            study.tell(trial, state=TrialState.FAIL)
            _write_trials(odir / "trials.csv", study, space)
            return 130
        wall = time.perf_counter() - t0
        if rc == -1:
            study.tell(trial, state=TrialState.PRUNED)
            print(f"tune {method}: trial {trial.number} pruned at {max(reported)} steps "
                  f"(IQM {reported[max(reported)]:.3f}) after {wall:.0f} s", flush=True)
        elif rc != 0 or not reported:
            study.tell(trial, state=TrialState.FAIL)
            print(f"tune {method}: trial {trial.number} failed (train.py status {rc}; log "
                  f"{run_parent / 'train.log'})", file=sys.stderr, flush=True)
            if rc == 130:
                _write_trials(odir / "trials.csv", study, space)
                return 130
        else:  # the last evaluation (at the run's end: its rollouts may take it a little past ``timesteps``)
            final = reported[max(reported)]
            study.tell(trial, final)
            print(f"tune {method}: trial {trial.number}: IQM {final:.3f} "
                  f"(validation, {len(names)} conditions x {len(VALIDATION_SEEDS)} seeds) in {wall:.0f} s", flush=True)
        _write_trials(odir / "trials.csv", study, space)
        done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if done:
            best = max(done, key=lambda t: t.value)
            _write_yaml(odir / "best.yml", trial_config(method, best.params))
    best = study.best_trial if study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) else None
    if best is not None:
        print(f"tune {method}: best trial {best.number}, IQM {best.value:.3f}: "
              + ", ".join(f"{k}={_fmt(v)}" for k, v in best.params.items()), flush=True)
    if not math.isfinite(float(best.value if best else math.nan)):
        return 1
    return 0
