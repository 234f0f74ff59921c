"""The training run: a new run or ``--resume``, its callbacks, and the model being trained as a controller.

The model being trained as a controller (:func:`live_policy`), the callbacks (checkpoints,
in-training evaluation, torch threads), a new run (:func:`run_training`), ``--resume``
(:func:`_resume`) and what both share (:func:`_learn`: learn, stop on SIGINT or SIGTERM with a
checkpoint, save, then the final benchmark).

A resumed run continues from the newest complete checkpoint exactly as an uninterrupted
run would (same training envs mid-episode, same random numbers, same evaluation seeds;
see :mod:`agents.train.checkpoints`), or says what it lost.
"""

from __future__ import annotations

import csv
import datetime
import io
import math
import os
import signal
import sys
import time
from pathlib import Path

from .. import config as cfg
from ..checks import BadValue
from ..policy import ObsNormalizer, TrainedPolicy, load_model, load_policy, run_dir_of
from ..residual import ResidualPolicy, make_base_controller
from .checkpoints import (FORMAT, Checkpoint, atomic_write, atomic_write_text, checkpoint_of_zip, clean_up,
                          load_trainer_state, names, restore_envs, restore_random_state, save_checkpoint, scan,
                          steps_of)
from .common import EXIT_INTERRUPTED, CLIError, warn
from .envs import make_train_env, probe_env, resolve_env_id
from .evaluation import benchmark_module, print_summary, run_final_benchmark, run_final_suite
from .prepare import RunSettings, build_model, check_run, resolve_new_run
from .rundir import (check_new_run, check_run_dir, new_format, open_new_run, open_run, read_json_object, read_run,
                     record_tree, update_run_json, versions, write_config)


# --------------------------------------------------------------------------- policies


def live_policy(model, hp: dict, base_controller=None):
    """The model being trained as a controller on raw observations (normalisation snapshot now)."""
    observe = hp["env_kwargs"].get("observe", "sensors")
    import torch

    policy = TrainedPolicy(model, ObsNormalizer.from_vecnormalize(model.get_vec_normalize_env()),
                           hp["frame_stack"], observe=observe, torch_threads=torch.get_num_threads())
    if hp["residual"]:
        policy = ResidualPolicy(policy, base_controller, hp["residual_scale"],
                                observe_base=hp.get("residual_observe_base", False))
    return policy


# --------------------------------------------------------------------------- callbacks


def _callbacks():
    from stable_baselines3.common.callbacks import BaseCallback

    class CheckpointEvery(BaseCallback):
        """A checkpoint every ``freq`` env steps (0: none), and one when ``flag["stop"]`` is set (a signal).

        Checkpoints are saved at the start of a rollout, where the previous update is done and
        the model, buffer and envs agree (see :mod:`agents.train.checkpoints`); after the
        stop checkpoint, the next step ends ``learn``. ``restore_noise``: the action noise of
        the checkpoint resumed from (``learn`` resets it before the first step).
        """

        def __init__(self, freq: int, ckpt_dir: Path, od, flag: dict, restore_noise=None):
            super().__init__()
            self.freq, self.ckpt_dir, self.od, self.flag = int(freq), Path(ckpt_dir), od, flag
            self.restore_noise = restore_noise
            self._next = math.inf

        def _on_training_start(self):
            if self.freq > 0:
                self._next = (self.num_timesteps // self.freq + 1) * self.freq
            if self.restore_noise is not None:
                self.model.action_noise = self.restore_noise
                self.restore_noise = None

        def _on_rollout_start(self):
            n = self.model.num_timesteps
            if self.flag["stop"] and self.flag["saved"] is None:
                self.flag["saved"] = save_checkpoint(self.model, self.ckpt_dir, self.od, interrupted=True)
                self.flag["saved_steps"] = n
            elif n >= self._next:
                save_checkpoint(self.model, self.ckpt_dir, self.od)
                self._next = (n // self.freq + 1) * self.freq
            else:
                return
            record_tree(self.od, "tb")

        def _on_step(self) -> bool:
            return self.flag["saved"] is None

    class EvalSummary(BaseCallback):
        """``hyperloop_env.benchmark.evaluate_summary`` every ``freq`` env steps, logged to TensorBoard."""

        def __init__(self, freq, evaluate, env_id, hp, seeds, scenarios, csv_path, base_controller=None,
                     curve=None):
            super().__init__()
            self.freq, self.evaluate, self.env_id, self.hp = int(freq), evaluate, env_id, hp
            self.seeds, self.scenarios, self.csv_path, self.base = list(seeds), list(scenarios), csv_path, \
                base_controller
            # [(condition name, env kwargs, scenario, base controller)] and curve.csv: per-condition episodes
            self.curve, self.curve_path = curve, (csv_path.parent / CURVE_FILE if curve else None)
            self._next = None

        def _on_training_start(self):
            self._next = (self.num_timesteps // self.freq + 1) * self.freq

        def _on_step(self) -> bool:
            if self.num_timesteps < self._next:
                return True
            self._next = (self.num_timesteps // self.freq + 1) * self.freq
            t0 = time.perf_counter()
            try:
                if self.curve:
                    s = self._evaluate_curve()
                else:
                    s = self.evaluate(live_policy(self.model, self.hp, self.base), self.env_id,
                                      self.hp["env_kwargs"], self.scenarios, self.seeds)
            except Exception as e:  # noqa: BLE001 - an evaluation failure must not lose the training run
                warn(f"in-training evaluation failed ({type(e).__name__}: {e}); evaluation turned off")
                self._next = math.inf
                return True
            for k in ("wk_rms_m_s2", "contacts", "mean_reward"):
                self.logger.record(f"eval/{k}", float(s[k]))
            self.logger.record("eval/time_s", time.perf_counter() - t0)
            self.logger.dump(self.num_timesteps)
            new = not self.csv_path.exists()
            with open(self.csv_path, "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(EVAL_COLUMNS)
                w.writerow([self.num_timesteps, s["wk_rms_m_s2"], s["contacts"], s["mean_reward"],
                            datetime.datetime.now().isoformat(timespec="seconds")])
            if self.verbose or self.model.verbose:
                print(f"eval @ {self.num_timesteps}: wk_rms {s['wk_rms_m_s2']:.3f} m/s^2, "
                      f"contacts {s['contacts']}, mean reward {s['mean_reward']:.1f}", flush=True)
            return True

        def _evaluate_curve(self) -> dict:
            """Every curve condition on the evaluation seeds: its episodes to curve.csv, their summary back."""
            from hyperloop_env.metrics.evaluation import episode_metrics, rollout

            rows, ms = [], []
            stamp = datetime.datetime.now().isoformat(timespec="seconds")
            for name, kwargs, scenario, base in self.curve:
                policy = live_policy(self.model, self.hp, base)
                for rec in rollout(policy, self.env_id, kwargs, scenario, self.seeds, name="eval"):
                    m = episode_metrics(rec)
                    ms.append(m)
                    rows.append([self.num_timesteps, name, m.seed, m.wk_rms_m_s2, m.termination, stamp])
            new = not self.curve_path.exists()
            with open(self.curve_path, "a", newline="") as f:
                w = csv.writer(f)
                if new:
                    w.writerow(CURVE_COLUMNS)
                w.writerows(rows)
            return {"wk_rms_m_s2": float(sum(m.wk_rms_m_s2 for m in ms) / len(ms)),
                    "contacts": int(sum(m.contact for m in ms)),
                    "mean_reward": float(sum(m.total_reward for m in ms) / len(ms))}

    class PinTorchThreads(BaseCallback):
        """Keeps torch at ``n`` CPU threads.

        hyperloop_env's parallel kernels (numba's OpenMP layer, its default), which the
        native vector env and the evaluator run, share torch's libgomp. In an earlier setup
        they raised torch's thread count through ``omp_set_num_threads``, which made SAC 3-4x
        slower on 2 cores (OpenMP barrier spinning). numba 0.68 with torch 2.13 keeps the
        count (checked 2026-12-13), but the check costs nothing, so the count is restored
        every step.
        """

        def __init__(self, n: int):
            super().__init__()
            self.n = int(n)

        def _pin(self):
            import torch

            if torch.get_num_threads() != self.n:
                torch.set_num_threads(self.n)

        def _on_step(self) -> bool:
            self._pin()
            return True

        def _on_rollout_end(self) -> None:
            self._pin()

    return CheckpointEvery, EvalSummary, PinTorchThreads


EVAL_COLUMNS = ["num_timesteps", "wk_rms_m_s2", "contacts", "mean_reward", "wall_time"]
#: with ``eval_conditions``: one row per in-training evaluation episode (the RL protocol's learning curves)
CURVE_FILE = "curve.csv"
CURVE_COLUMNS = ["num_timesteps", "condition", "seed", "wk_rms_m_s2", "termination", "wall_time"]


def curve_conditions(env_id: str, hp: dict) -> list[tuple] | None:
    """``eval_conditions`` resolved: ``[(name, env kwargs, scenario, residual base or None)]`` (None if unset).

    Each named condition of the suite ``benchmark_suite`` (default standard) over the run's
    ``env_kwargs``; a residual gets its base controller designed for that condition, as the
    suite does.
    """
    names = hp.get("eval_conditions")
    if not names:
        return None
    from hyperloop_env.benchmark.suite import load_suite

    suite = load_suite(hp.get("benchmark_suite") or "standard", check_envs=False)
    by_name = {c.name: c for c in suite.conditions}
    out = []
    for name in names:
        kwargs = {**dict(hp["env_kwargs"]), **dict(by_name[name].env_kwargs)}
        scenario = kwargs.pop("scenario", "roughness")
        base = None
        if hp["residual"]:
            probe = probe_env(env_id, {**kwargs, "scenario": scenario})
            base = make_base_controller(hp["residual_base"], probe)
            probe.close()
        out.append((name, kwargs, scenario, base))
    return out

#: the signals that stop training with a checkpoint (SIGTERM: what cluster schedulers send before a kill)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


# --------------------------------------------------------------------------- a new run


def run_training(args) -> int:
    """A new run (or ``--resume``): checked whole before its directory is created."""
    if args.resume is not None:
        return _resume(args)
    s = resolve_new_run(args)
    bench_seeds = args.eval_seeds or cfg.seed_list(s.hp["benchmark_seeds"])
    check_run(s, bench_seeds)
    check_new_run(Path(args.out), s.name)
    venv, model = build_model(s, args.device, args.verbose)
    try:
        with open_new_run(Path(args.out), s.name) as od:
            write_config(od, s.algo, s.env_id, s.hp)
            update_run_json(od, algo=s.algo, env_id=s.env_id, seed=s.seed, name=od.path.name,
                             residual=s.hp["residual"], created=datetime.datetime.now().isoformat(timespec="seconds"),
                             argv=sys.argv[1:], versions=versions(), checkpoint_format=FORMAT,
                             training_seeds=s.training_seeds, eval_seeds=cfg.seed_list(s.hp["eval_seeds"]),
                             **({"training_seeds_below": cfg.EVAL_SEED_BASE} if s.hp.get("conditions") else {}))
            return _learn(od, model, venv, s, args, resumed=False)
    finally:
        venv.close()


# --------------------------------------------------------------------------- --resume


def _resume(args) -> int:
    target = Path(args.resume)
    if target.is_file():
        if target.suffix != ".zip":
            raise CLIError(f"--resume expects a run directory or a checkpoint .zip, got {target}")
        run_dir = run_dir_of(target)
    elif target.is_dir():
        run_dir = target
    else:
        raise CLIError(f"--resume: no such run directory or checkpoint: {target}")
    algo, env_id, seed, hp = read_run(run_dir)
    env_id = resolve_env_id(env_id)
    if args.algo and args.algo != algo:
        raise CLIError(f"--algo {args.algo} does not match the run's algorithm {algo} ({run_dir})")
    ignored = [f for f, v in (("--env", args.env), ("--n-envs", args.n_envs), ("--residual", args.residual),
                              ("--config", args.config), ("--name", args.name), ("--env-kwargs", args.env_kwargs))
               if v]
    if ignored:
        warn(f"--resume takes the run's own settings; ignoring {', '.join(ignored)}")
    if args.timesteps:
        try:  # the same check (and ceiling) as a new run's
            hp["n_timesteps"] = cfg.CHECKS["n_timesteps"](int(args.timesteps), hp, algo)
        except BadValue as e:
            raise CLIError(f"--timesteps: n_timesteps: expected {e.expected}, got {args.timesteps}") from None
    conf = str(run_dir / "config.yml")
    s = RunSettings(algo, env_id, hp, {k: conf for k in hp}, seed, run_dir.name)
    check_run(s, args.eval_seeds)
    check_run_dir(run_dir)
    norm = cfg.normalize_kwargs(hp) is not None
    off_policy = algo in ("sac", "td3")
    with open_run(run_dir) as od:
        ckpt_dir = run_dir / "checkpoints"
        found = scan(ckpt_dir, new_format(run_dir))
        removed = clean_up(found, run_dir, od.listed())
        if removed:
            print(f"removed what an interrupted write left in {run_dir}: {', '.join(removed)}", flush=True)
        for n, why in sorted(found.damaged.items()):
            warn(f"checkpoint {n} is damaged ({why}): not resumed from, left in place")
        c = _chosen_checkpoint(target, run_dir, found)
        meta = read_json_object(run_dir / "run.json")
        training_seeds = meta.get("training_seeds") or s.training_seeds  # None: a mixture (drawn below 1,000,000)
        training_seeds = None if training_seeds is None else list(training_seeds)
        restore_noise = None
        if c is None:
            print(f"{run_dir} has no complete checkpoint: starting the run again from step 0 with its own settings",
                  flush=True)
            venv, model = build_model(s, args.device, args.verbose)
            steps = 0
        else:
            try:
                model = load_model(c.model, algo, device=args.device, for_training=True)
            except (FileNotFoundError, ValueError) as e:
                raise CLIError(f"--resume: {e}") from None
            model.verbose = args.verbose
            steps = int(model.num_timesteps)
            lost = c.lost(off_policy, norm)
            trainer = None
            if c.trainer is not None:
                try:
                    trainer = load_trainer_state(c.trainer)
                except ValueError as e:
                    lost.append(f"{e}: the training envs restart on new seeds and the random generators are "
                                "reseeded, so the run will not match an uninterrupted one")
            if trainer is not None:
                venv = restore_envs(trainer, c.vecnormalize if norm else None, cfg.normalize_kwargs(hp))
                force_reset = False
            else:
                # new seeds for the continued run (the first ones would replay the tracks already seen), still
                # below the evaluation seeds
                env_seed = (seed + steps) % (cfg.EVAL_SEED_BASE - hp["n_envs"])
                venv = make_train_env(algo, env_id, hp, env_seed,
                                      vecnormalize_path=c.vecnormalize if norm else None)
                if training_seeds is not None:
                    training_seeds += [x for x in range(env_seed, env_seed + hp["n_envs"]) if x not in training_seeds]
                force_reset = True
            try:
                model.set_env(venv, force_reset=force_reset)
            except ValueError as e:
                venv.close()
                raise CLIError(f"--resume: {c.model} does not fit the run's env: {e}") from None
            if off_policy and c.replay_buffer is not None:
                try:
                    model.load_replay_buffer(str(c.replay_buffer))
                except Exception as e:  # noqa: BLE001
                    venv.close()
                    raise CLIError(f"--resume: cannot load {c.replay_buffer}: {type(e).__name__}: {e}") from None
            if trainer is not None:
                restore_random_state(model, trainer)
                restore_noise = trainer.get("action_noise")
            for line in lost:
                warn(f"resume: {line}")
            how = "exactly where it stopped" if not lost else "see the warnings above for what is lost"
            print(f"resuming {run_dir} from {c.model.name} at {steps} steps ({how})", flush=True)
        try:
            _supersede(od, found, steps)
            fields = {"training_seeds": None if training_seeds is None else sorted(training_seeds), "finished": False}
            if args.timesteps:
                write_config(od, algo, env_id, hp)
            update_run_json(od, **fields)
            return _learn(od, model, venv, s, args, resumed=True, restore_noise=restore_noise)
        finally:
            venv.close()


def _chosen_checkpoint(target: Path, run_dir: Path, found) -> Checkpoint | None:
    """The checkpoint ``--resume target`` continues from (None: none, start from step 0)."""
    if target.is_file():
        if target.resolve() == (run_dir / "model.zip").resolve():
            vn = run_dir / "vecnormalize.pkl"
            return Checkpoint(-1, target, vn if vn.is_file() else None, None, None, marked=False)
        c = checkpoint_of_zip(found, target)
        if c is None:
            n = steps_of(target)
            why = ("its write did not finish (no marker)" if n in found.partial else
                   f"it is damaged ({found.damaged[n]})" if n in found.damaged else "it is not a complete checkpoint")
            raise CLIError(f"--resume: cannot continue from {target}: {why}; continue from the newest complete "
                           f"one with --resume {run_dir}")
        return c
    if found.complete:
        return found.complete[-1]
    if (run_dir / "model.zip").is_file():
        vn = run_dir / "vecnormalize.pkl"
        warn(f"no checkpoint in {run_dir / 'checkpoints'}; resuming from {run_dir / 'model.zip'}")
        return Checkpoint(-1, run_dir / "model.zip", vn if vn.is_file() else None, None, None, marked=False)
    return None


def _supersede(od, found, steps: int) -> None:
    """Move what belongs to the lost part of the run (after ``steps``) aside, so it is neither mixed with the
    continued run nor lost: newer checkpoints into ``checkpoints/superseded-<time>/``, later rows of
    ``evaluations.csv`` (and ``curve.csv``) into ``evaluations_superseded.csv`` (``curve_superseded.csv``)."""
    run_dir = od.path
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    newer = [c for c in found.complete if c.steps > steps]
    if newer:
        dest = run_dir / "checkpoints" / f"superseded-{stamp}"
        moved = []
        for c in newer:
            for f in names(c.steps).values():
                src = run_dir / "checkpoints" / f
                if src.is_file():
                    rel = str(dest.relative_to(run_dir) / f)
                    od.claim(rel)
                    dest.mkdir(parents=True, exist_ok=True)
                    os.replace(src, run_dir / rel)
                    moved.append(f)
        print(f"moved the checkpoints after step {steps} ({', '.join(str(c.steps) for c in newer)}) to "
              f"{dest.relative_to(run_dir)}/: the continued run replaces that part of the run", flush=True)
    for file, columns in (("evaluations.csv", EVAL_COLUMNS), (CURVE_FILE, CURVE_COLUMNS)):
        _supersede_rows(od, run_dir / file, columns, steps)


def _supersede_rows(od, path: Path, columns: list[str], steps: int) -> None:
    """Move the rows of ``path`` (first column: env steps) after ``steps`` to ``<stem>_superseded.csv``."""
    if not path.is_file():
        return
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = (rows[0], rows[1:]) if rows and rows[0] == columns else (columns, rows)
    keep, later = [], []
    for row in body:
        try:
            (keep if int(row[0]) <= steps else later).append(row)
        except (IndexError, ValueError):
            later.append(row)  # a line cut short by a kill
    if not later:
        return
    aside = path.with_name(f"{path.stem}_superseded.csv")
    od.claim(aside.name)
    new = not aside.exists()
    with open(aside, "a", newline="") as f:
        w = csv.writer(f)
        if new:
            w.writerow(header)
        w.writerows(later)
    buf = io.StringIO()
    csv.writer(buf).writerows([header, *keep])
    atomic_write_text(path, buf.getvalue())
    print(f"moved {len(later)} evaluation row(s) after step {steps} from {path.name} to {aside.name}", flush=True)


# --------------------------------------------------------------------------- learn, save, benchmark


def _learn(od, model, venv, s: RunSettings, args, resumed: bool, restore_noise=None) -> int:
    import stable_baselines3

    hp, algo, env_id = s.hp, s.algo, s.env_id
    run_dir = od.path
    ckpt_dir = run_dir / "checkpoints"
    model.tensorboard_log = str(run_dir / "tb")
    remaining = int(hp["n_timesteps"]) - int(model.num_timesteps)
    CheckpointEvery, EvalSummary, PinTorchThreads = _callbacks()
    flag = {"stop": None, "saved": None, "saved_steps": None}
    callbacks = [CheckpointEvery(hp["checkpoint_freq"], ckpt_dir, od, flag, restore_noise)]
    if hp["eval_freq"] > 0:
        bench = benchmark_module()
        if bench is not None:
            base = None
            if hp["residual"]:
                probe = probe_env(env_id, hp["env_kwargs"])
                base = make_base_controller(hp["residual_base"], probe)
                probe.close()
            od.claim("evaluations.csv")
            curve = curve_conditions(env_id, hp)
            if curve:
                od.claim(CURVE_FILE)
            callbacks.append(EvalSummary(hp["eval_freq"], bench.evaluate_summary, env_id, hp,
                                         cfg.seed_list(hp["eval_seeds"]), hp["eval_scenarios"],
                                         run_dir / "evaluations.csv", base, curve))
    callbacks.append(PinTorchThreads(args.threads))

    if remaining > 0:
        def on_signal(signum, frame):
            name = signal.Signals(signum).name
            flag["stop"] = name
            # a second one acts at once
            signal.signal(signum, signal.default_int_handler if signum == signal.SIGINT else signal.SIG_DFL)
            again = "Ctrl-C" if signum == signal.SIGINT else name
            print(f"\n{name}: saving a checkpoint at the end of this iteration ({again} again to quit without one)",
                  file=sys.stderr, flush=True)

        previous = {sig: signal.signal(sig, on_signal) for sig in STOP_SIGNALS}
        progress = not args.no_progress
        if progress:
            try:
                import rich  # noqa: F401
                import tqdm  # noqa: F401
            except ImportError:
                warn("tqdm and rich are needed for the progress bar; training without it")
                progress = False
        print(f"training {algo.upper()} on {env_id} for {remaining} steps "
              f"({hp['n_envs']} env{'s' if hp['n_envs'] > 1 else ''}{', residual' if hp['residual'] else ''}) "
              f"-> {run_dir}", flush=True)
        t0 = time.perf_counter()
        start_steps = int(model.num_timesteps)
        try:
            # reset_num_timesteps=False also for a run started again from step 0: its TensorBoard run goes on
            model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=progress,
                        reset_num_timesteps=not resumed, tb_log_name=algo.upper())
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            record_tree(od, "tb")
        dt = time.perf_counter() - t0
        steps = int(model.num_timesteps) - start_steps
        print(f"trained {steps} steps in {dt:.0f} s ({steps / max(dt, 1e-9):.0f} steps/s)", flush=True)
        if flag["stop"]:
            if flag["saved"] is None:  # learn reached its end before the next iteration: the state is whole here
                flag["saved"] = save_checkpoint(model, ckpt_dir, od, interrupted=True)
                flag["saved_steps"] = int(model.num_timesteps)
            update_run_json(od, num_timesteps=flag["saved_steps"], last_session_steps_per_s=steps / max(dt, 1e-9))
            record_tree(od, "tb")
            print(f"saved {flag['saved']} ({flag['saved_steps']} steps); continue with: "
                  f"python train.py --resume {run_dir}", file=sys.stderr, flush=True)
            return EXIT_INTERRUPTED
        update_run_json(od, num_timesteps=int(model.num_timesteps), last_session_steps_per_s=steps / max(dt, 1e-9))
    else:
        print(f"{run_dir}: already at {model.num_timesteps} >= n_timesteps {hp['n_timesteps']} steps; "
              "nothing to train", flush=True)

    if remaining > 0 and not (ckpt_dir / names(int(model.num_timesteps))["marker"]).is_file():
        save_checkpoint(model, ckpt_dir, od)  # so that --resume of a finished run continues from its last step
    od.claim("model.zip")
    atomic_write(run_dir / "model.zip", model.save)
    vn = model.get_vec_normalize_env()
    if vn is not None:
        od.claim("vecnormalize.pkl")
        atomic_write(run_dir / "vecnormalize.pkl", lambda p: vn.save(str(p)))
    update_run_json(od, num_timesteps=int(model.num_timesteps), finished=True,
                     stable_baselines3=stable_baselines3.__version__)
    record_tree(od, "tb")
    print(f"saved {run_dir / 'model.zip'}", flush=True)

    if not args.no_benchmark:
        # through the saved files, as --eval-only and `python -m hyperloop_env.benchmark --model` load it
        try:
            policy = load_policy(run_dir / "model.zip", env_id=env_id, env_kwargs=hp["env_kwargs"],
                                 device=args.device, algo=algo, hyperparams=hp, torch_threads=args.threads)
        except (FileNotFoundError, ValueError) as e:
            raise CLIError(f"cannot reload the saved model for the benchmark: {e}", code=1) from None
        seeds = args.eval_seeds or cfg.seed_list(hp["benchmark_seeds"])
        scenarios = args.scenarios or hp["benchmark_scenarios"]
        agent = algo + ("_residual" if hp["residual"] else "")
        meta = read_json_object(run_dir / "run.json")
        if hp.get("benchmark_suite") and not (args.eval_seeds or args.scenarios):
            run_final_suite(agent, run_dir / "model.zip", hp, od, progress=not args.no_progress, env_id=env_id)
            return 0
        result = run_final_benchmark(agent, policy, env_id, hp, seeds, scenarios, od,
                                     meta.get("training_seeds") or s.training_seeds, progress=not args.no_progress,
                                     training_seeds_complete="training_seeds" in meta)
        if result is not None:
            print_summary(result, agent)
            print(f"wrote {run_dir / 'report.md'}, {run_dir / 'metrics.json'}, {run_dir / 'metrics.csv'}")
    return 0
