"""Train SAC, PPO or TD3 on a hyperloop_env task, checkpoint, resume, and benchmark the result.

``python train.py`` (see :func:`build_parser` for the flags) trains the default
SAC agent on ``hyperloop_env/HyperloopPod-v0`` and writes ``runs/<name>/``::

    model.zip            the trained agent (SB3 zip)
    vecnormalize.pkl     observation / reward normalisation statistics (if normalize)
    config.yml           the resolved hyperparameters, keyed by env id (usable as --config)
    run.json             algo, env id, seed, versions, command line, final step count
    checkpoints/         every checkpoint_freq steps and at the end: rl_model_<N>_steps.zip,
                         rl_model_vecnormalize_<N>_steps.pkl, rl_model_replay_buffer_<N>_steps.pkl
                         (the latest only), state.json (the latest complete checkpoint)
    tb/                  TensorBoard logs (eval/wk_rms_m_s2 from the in-training evaluation)
    evaluations.csv      the in-training evaluations (steps, Wk RMS, contacts, mean reward)
    metrics.json, metrics.csv, report.md, figures/
                         the final benchmark: the agent beside passive, lead, lead_pd,
                         skyhook and lqr on held-out seeds (>= 1_000_000; training seeds
                         stay below)

The LQR is a full-state controller: it is evaluated on a copy of the agent's env
config with ``observe="state"`` (same tracks and seeds; the evaluator builds each
policy's env in its own observation mode), so with the default sensor
observations it is an oracle with information the agent does not have.

The agent is evaluated through :class:`agents.policy.TrainedPolicy`, which applies
the saved VecNormalize statistics and the frame stack to raw observations, so the
shared evaluator calls it like any classical controller (and
:class:`agents.residual.ResidualPolicy` on top for a residual agent).

Ctrl-C during training stops at the next step, saves a checkpoint (model, replay
buffer, VecNormalize, state.json) and exits with status 130; ``--resume runs/<name>``
continues from it with the step count and the TensorBoard run carried on.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import os
import shutil
import signal
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from . import config as cfg
from .policy import ObsNormalizer, TrainedPolicy, companion_files, detect_algo, load_model, load_policy, run_dir_of

__all__ = ["main", "build_parser", "resolve_env_id", "make_train_env", "live_policy", "CLIError"]

DEFAULT_ENV = "hyperloop_env/HyperloopPod-v0"
BASELINES = ("passive", "lead", "lead_pd", "skyhook", "lqr")
CHECKPOINT_PREFIX = "rl_model"
EXIT_INTERRUPTED = 130


class CLIError(Exception):
    """A user error: printed argparse-style, exit status ``code``."""

    def __init__(self, message: str, code: int = 2):
        super().__init__(message)
        self.code = code


def _warn(msg: str):
    print(f"warning: {msg}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- arguments


def _parse_seeds(text: str) -> list[int]:
    """``N`` (a count: N seeds from 1_000_000; a number >= 1_000_000 is that one seed), ``A-B`` or ``A,B,C``."""
    from hyperloop_env.evaluation import parse_seed_spec

    try:
        spec = parse_seed_spec(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N, A-B or A,B,C (integers), got {text!r}") from None
    if isinstance(spec, list):
        return spec
    return [spec] if spec >= cfg.EVAL_SEED_BASE else cfg.seed_list(spec)


def _parse_scenarios(text: str) -> list[str]:
    from hyperloop_env.envs.core import SCENARIOS

    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in names if s not in SCENARIOS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown scenario(s) {bad or text!r}; choose from {', '.join(SCENARIOS)}")
    return names


def _positive_int(text: str) -> int:
    try:
        v = int(float(text)) if "e" in text.lower() else int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py",
        description="Train an SB3 agent (SAC, PPO, TD3) on a hyperloop_env task, then benchmark it against the "
                    "classical controllers. Hyperparameters: agents/hyperparams/<algo>.yml, keyed by env id.",
    )
    p.add_argument("--algo", choices=cfg.ALGOS, default=None, help="algorithm (default sac)")
    p.add_argument("--env", default=None, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument("--timesteps", type=_positive_int, default=None, help="total env steps (overrides n_timesteps)")
    p.add_argument("--seed", type=int, default=0, help="training seed (the envs use seed .. seed+n_envs-1, "
                                                        "all below 1_000_000)")
    p.add_argument("--n-envs", type=_positive_int, default=None,
                   help="parallel envs (PPO: the native batched vector env when > 1; SAC/TD3: DummyVecEnv copies)")
    p.add_argument("--residual", action="store_true", help="train a residual on the lead_pd controller")
    p.add_argument("--config", default=None, metavar="PATH", help="YAML overriding the default hyperparameters")
    p.add_argument("--out", default="runs", help="parent folder of the run directory (default runs/)")
    p.add_argument("--name", default=None, help="run name (default {algo}_{env}_{seed})")
    p.add_argument("--resume", default=None, metavar="PATH",
                   help="continue a run: its directory (latest checkpoint) or a checkpoint zip")
    p.add_argument("--eval-only", default=None, metavar="MODEL",
                   help="benchmark a saved model zip (with its vecnormalize.pkl) and do not train")
    p.add_argument("--eval-seeds", type=_parse_seeds, default=None,
                   help="final benchmark seeds: N (N seeds from 1_000_000), one seed S >= 1_000_000, A-B or "
                        "A,B,C (default benchmark_seeds)")
    p.add_argument("--scenarios", type=_parse_scenarios, default=None,
                   help="final benchmark scenarios, comma-separated (default benchmark_scenarios)")
    p.add_argument("--no-benchmark", action="store_true", help="skip the final benchmark")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--device", default="cpu", help="torch device (default cpu: small MLPs run faster there)")
    p.add_argument("--threads", type=_positive_int, default=1,
                   help="torch CPU threads (default 1: fastest for these small networks)")
    p.add_argument("--verbose", type=int, default=0, help="SB3 verbosity")
    return p


# --------------------------------------------------------------------------- env


def cli_overrides(args) -> dict:
    """The hyperparameters that ``--timesteps``, ``--n-envs`` and ``--residual`` set (shared with agents.sweep)."""
    overrides = {}
    if args.timesteps:
        overrides["n_timesteps"] = int(args.timesteps)
    if args.n_envs:
        overrides["n_envs"] = int(args.n_envs)
    if args.residual:
        overrides["residual"] = True
    return overrides


def resolve_env_id(env_id: str | None) -> str:
    """A registered env id (``HyperloopPod-v0`` is accepted for ``hyperloop_env/HyperloopPod-v0``)."""
    import gymnasium as gym

    import hyperloop_env  # noqa: F401  (registers the ids)

    env_id = env_id or DEFAULT_ENV
    if env_id.startswith("hyperloop_env:"):
        env_id = env_id.split(":", 1)[1]
    if env_id in gym.registry:
        return env_id
    if f"hyperloop_env/{env_id}" in gym.registry:
        return f"hyperloop_env/{env_id}"
    ids = sorted(k for k in gym.registry if k.startswith("hyperloop_env/"))
    raise CLIError(f"unknown env id {env_id!r}; registered hyperloop ids: {', '.join(ids)}")


def env_short_name(env_id: str) -> str:
    """``hyperloop_env/HyperloopPod-v0`` -> ``HyperloopPod``."""
    short = env_id.split("/", 1)[-1]
    return short.rsplit("-v", 1)[0] if "-v" in short else short


def complete_env_kwargs(env_kwargs: dict) -> dict:
    """Add ``max_episode_steps`` when ``episode_s`` is set without it (the time limit must match the track)."""
    kw = dict(env_kwargs)
    if "episode_s" in kw and "max_episode_steps" not in kw:
        kw["max_episode_steps"] = int(round(float(kw["episode_s"]) / float(kw.get("control_dt_s", 0.005))))
    return kw


def _probe_env(env_id: str, env_kwargs: dict):
    import gymnasium as gym

    import hyperloop_env  # noqa: F401  (registers the ids)

    try:
        return gym.make(env_id, **env_kwargs)
    except (TypeError, ValueError, gym.error.Error) as e:
        raise CLIError(f"env_kwargs {env_kwargs!r} do not fit {env_id}: {e}") from None


def make_train_env(algo: str, env_id: str, hp: dict, seed: int, vecnormalize_path: str | Path | None = None):
    """The training VecEnv: envs (+ residual) -> VecFrameStack -> VecNormalize, as ``hp`` says.

    PPO with ``n_envs > 1`` steps the native batched vector env
    (:func:`hyperloop_env.envs.sb3.make_sb3_vec_env`); otherwise ``DummyVecEnv``
    over ``n_envs`` single envs, seeded ``seed + i``. ``vecnormalize_path`` restores
    saved statistics (resume).
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecMonitor, VecNormalize

    from .residual import ResidualWrapper, VecResidualWrapper

    n_envs = int(hp["n_envs"])
    env_kwargs = dict(hp["env_kwargs"])
    _probe_env(env_id, env_kwargs).close()  # clear error for bad env_kwargs
    if algo == "ppo" and n_envs > 1:
        from hyperloop_env.envs.sb3 import make_sb3_vec_env

        venv = make_sb3_vec_env(env_id, n_envs=n_envs, seed=seed, **env_kwargs)
        if hp["residual"]:
            venv = VecResidualWrapper(venv, base=hp["residual_base"], scale=hp["residual_scale"])
        venv = VecMonitor(venv)
    else:
        wrapper, wrapper_kwargs = None, None
        if hp["residual"]:
            wrapper, wrapper_kwargs = ResidualWrapper, {"base": hp["residual_base"], "scale": hp["residual_scale"]}
        venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, vec_env_cls=DummyVecEnv,
                            wrapper_class=wrapper, wrapper_kwargs=wrapper_kwargs)
    if hp["frame_stack"] > 1:
        # the stack goes inside VecNormalize: off-policy algorithms store VecNormalize's original
        # observations in the replay buffer, which must then be the stacked ones
        venv = VecFrameStack(venv, n_stack=int(hp["frame_stack"]))
    norm = cfg.normalize_kwargs(hp)
    if vecnormalize_path is not None and Path(vecnormalize_path).is_file():
        try:
            venv = VecNormalize.load(str(vecnormalize_path), venv)
        except Exception as e:  # noqa: BLE001
            raise CLIError(f"cannot load {vecnormalize_path}: {type(e).__name__}: {e}") from None
        venv.training = True
    elif norm is not None:
        if vecnormalize_path is not None:
            _warn(f"{vecnormalize_path} not found: normalisation statistics start afresh")
        venv = VecNormalize(venv, **norm)
    return venv


# --------------------------------------------------------------------------- policies


def live_policy(model, hp: dict, base_controller=None):
    """The model being trained as a controller on raw observations (normalisation snapshot now)."""
    from .residual import ResidualPolicy

    observe = hp["env_kwargs"].get("observe", "sensors")
    import torch

    policy = TrainedPolicy(model, ObsNormalizer.from_vecnormalize(model.get_vec_normalize_env()),
                           hp["frame_stack"], observe=observe, torch_threads=torch.get_num_threads())
    if hp["residual"]:
        policy = ResidualPolicy(policy, base_controller, hp["residual_scale"])
    return policy


def _benchmark_module():
    try:
        from hyperloop_env import benchmark
    except ImportError as e:
        _warn(f"hyperloop_env.benchmark is not importable ({e}); skipping evaluation")
        return None
    return benchmark


# --------------------------------------------------------------------------- callbacks


def _atomic_save(save, path: Path):
    """``save(tmp)`` then rename onto ``path``, so a file that exists is complete."""
    tmp = path.with_name(f".{path.name}.tmp{path.suffix}")
    save(tmp)
    os.replace(tmp, path)


def save_checkpoint(model, ckpt_dir: Path, interrupted: bool = False, keep_replay_buffers: int = 1) -> Path:
    """Model + replay buffer + VecNormalize at ``model.num_timesteps``, then ``state.json``.

    File names follow SB3's CheckpointCallback (``rl_model_<N>_steps.zip``,
    ``rl_model_replay_buffer_<N>_steps.pkl``, ``rl_model_vecnormalize_<N>_steps.pkl``);
    each is written to a temporary name and renamed, and ``state.json`` (written
    last) names the latest complete checkpoint. Older replay buffers are deleted,
    keeping ``keep_replay_buffers``.
    """
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    n = int(model.num_timesteps)
    zip_path = ckpt_dir / f"{CHECKPOINT_PREFIX}_{n}_steps.zip"
    _atomic_save(model.save, zip_path)
    state = {"num_timesteps": n, "checkpoint": zip_path.name, "replay_buffer": None, "vecnormalize": None,
             "interrupted": bool(interrupted), "time": datetime.datetime.now().isoformat(timespec="seconds")}
    if getattr(model, "replay_buffer", None) is not None:
        rb = ckpt_dir / f"{CHECKPOINT_PREFIX}_replay_buffer_{n}_steps.pkl"
        _atomic_save(model.save_replay_buffer, rb)
        state["replay_buffer"] = rb.name
    vn = model.get_vec_normalize_env()
    if vn is not None:
        vp = ckpt_dir / f"{CHECKPOINT_PREFIX}_vecnormalize_{n}_steps.pkl"
        _atomic_save(lambda p: vn.save(str(p)), vp)
        state["vecnormalize"] = vp.name
    _atomic_save(lambda p: p.write_text(json.dumps(state, indent=2)), ckpt_dir / "state.json")
    buffers = sorted(ckpt_dir.glob(f"{CHECKPOINT_PREFIX}_replay_buffer_*_steps.pkl"), key=_steps_of)
    for old in buffers[:-keep_replay_buffers] if keep_replay_buffers > 0 else buffers:
        if old.name != state["replay_buffer"]:
            old.unlink(missing_ok=True)
    return zip_path


def _steps_of(path: Path) -> int:
    try:
        return int(path.name.rsplit("_steps", 1)[0].rsplit("_", 1)[1])
    except (IndexError, ValueError):
        return -1


def _callbacks():
    from stable_baselines3.common.callbacks import BaseCallback

    class CheckpointEvery(BaseCallback):
        """A checkpoint (see :func:`save_checkpoint`) every ``freq`` env steps."""

        def __init__(self, freq: int, ckpt_dir: Path):
            super().__init__()
            self.freq, self.ckpt_dir = int(freq), Path(ckpt_dir)
            self._next = None

        def _on_training_start(self):
            self._next = (self.num_timesteps // self.freq + 1) * self.freq

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next:
                save_checkpoint(self.model, self.ckpt_dir)
                self._next = (self.num_timesteps // self.freq + 1) * self.freq
            return True

    class EvalSummary(BaseCallback):
        """``hyperloop_env.benchmark.evaluate_summary`` every ``freq`` env steps, logged to TensorBoard."""

        def __init__(self, freq, evaluate, env_id, hp, seeds, scenarios, csv_path, base_controller=None):
            super().__init__()
            self.freq, self.evaluate, self.env_id, self.hp = int(freq), evaluate, env_id, hp
            self.seeds, self.scenarios, self.csv_path, self.base = list(seeds), list(scenarios), csv_path, \
                base_controller
            self._next = None

        def _on_training_start(self):
            self._next = (self.num_timesteps // self.freq + 1) * self.freq

        def _on_step(self) -> bool:
            if self.num_timesteps < self._next:
                return True
            self._next = (self.num_timesteps // self.freq + 1) * self.freq
            t0 = time.perf_counter()
            try:
                s = self.evaluate(live_policy(self.model, self.hp, self.base), self.env_id, self.hp["env_kwargs"],
                                  self.scenarios, self.seeds)
            except Exception as e:  # noqa: BLE001 - an evaluation failure must not lose the training run
                _warn(f"in-training evaluation failed ({type(e).__name__}: {e}); evaluation turned off")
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
                    w.writerow(["num_timesteps", "wk_rms_m_s2", "contacts", "mean_reward", "wall_time"])
                w.writerow([self.num_timesteps, s["wk_rms_m_s2"], s["contacts"], s["mean_reward"],
                            datetime.datetime.now().isoformat(timespec="seconds")])
            if self.verbose or self.model.verbose:
                print(f"eval @ {self.num_timesteps}: wk_rms {s['wk_rms_m_s2']:.3f} m/s^2, "
                      f"contacts {s['contacts']}, mean reward {s['mean_reward']:.1f}", flush=True)
            return True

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

    class StopOnFlag(BaseCallback):
        """Stops ``learn`` at the next step once ``flag["stop"]`` is set (by the SIGINT handler)."""

        def __init__(self, flag):
            super().__init__()
            self.flag = flag

        def _on_step(self) -> bool:
            return not self.flag["stop"]

    return CheckpointEvery, EvalSummary, StopOnFlag, PinTorchThreads


# --------------------------------------------------------------------------- run directory


def _fresh_run_dir(out: Path, name: str) -> Path:
    run = out / name
    k = 1
    while run.exists() and any(run.iterdir()):
        k += 1
        run = out / f"{name}_{k}"
    if k > 1:
        _warn(f"{out / name} exists; writing this run to {run} (use --resume {out / name} to continue that one)")
    run.mkdir(parents=True, exist_ok=True)
    return run


def _write_config(run_dir: Path, algo: str, env_id: str, hp: dict):
    import yaml

    header = (f"# Resolved {algo} hyperparameters of this run (defaults + --config + flags).\n"
              f"# Reuse with: python train.py --algo {algo} --env {env_id} --config {run_dir / 'config.yml'}\n")
    (run_dir / "config.yml").write_text(header + yaml.safe_dump({env_id: hp}, sort_keys=False))


def _versions() -> dict:
    import gymnasium
    import stable_baselines3
    import torch

    import hyperloop_env

    return {"hyperloop_env": hyperloop_env.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "python": sys.version.split()[0]}


def _update_run_json(run_dir: Path, **fields):
    path = run_dir / "run.json"
    data = {}
    if path.is_file():
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError:
            data = {}
    data.update(fields)
    _atomic_save(lambda p: p.write_text(json.dumps(data, indent=2)), path)


def _read_run(run_dir: Path) -> tuple[str, str, int, dict]:
    """(algo, env_id, seed, hyperparameters) of an existing run directory."""
    import yaml

    meta_path, conf_path = run_dir / "run.json", run_dir / "config.yml"
    if not meta_path.is_file() or not conf_path.is_file():
        raise CLIError(f"{run_dir} is not a run directory of train.py (needs run.json and config.yml)")
    try:
        meta = json.loads(meta_path.read_text())
        data = yaml.safe_load(conf_path.read_text())
        algo, env_id, seed = meta["algo"], meta["env_id"], int(meta.get("seed", 0))
        hp = data[env_id]
    except (json.JSONDecodeError, yaml.YAMLError, KeyError, TypeError, ValueError) as e:
        raise CLIError(f"{run_dir}: unreadable run.json / config.yml ({type(e).__name__}: {e})") from None
    try:
        hp = cfg.validate_hyperparams(algo, hp)
    except ValueError as e:
        raise CLIError(f"{conf_path}: {e}") from None
    return algo, env_id, seed, hp


def find_checkpoint(path: str | Path) -> tuple[Path, Path]:
    """(checkpoint zip, run dir) for ``--resume PATH`` (a run directory or a zip)."""
    p = Path(path)
    if p.is_file():
        if p.suffix != ".zip":
            raise CLIError(f"--resume expects a run directory or a checkpoint .zip, got {p}")
        return p, run_dir_of(p)
    if not p.is_dir():
        raise CLIError(f"--resume: no such run directory or checkpoint: {p}")
    ck = p / "checkpoints"
    state = ck / "state.json"
    if state.is_file():
        try:
            zp = ck / json.loads(state.read_text())["checkpoint"]
            if zp.is_file():
                return zp, p
        except (json.JSONDecodeError, KeyError, TypeError):
            _warn(f"{state} is unreadable; looking for the newest checkpoint")
    zips = sorted((z for z in ck.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip") if not z.name.startswith(".")),
                  key=_steps_of) if ck.is_dir() else []
    if zips:
        return zips[-1], p
    if (p / "model.zip").is_file():
        _warn(f"no checkpoint in {ck}; resuming from {p / 'model.zip'} (without a replay buffer)")
        return p / "model.zip", p
    raise CLIError(f"--resume: no checkpoint (checkpoints/{CHECKPOINT_PREFIX}_<N>_steps.zip) or model.zip in {p}")


# --------------------------------------------------------------------------- benchmark


def run_final_benchmark(agent_name: str, agent_policy, env_id: str, hp: dict, seeds, scenarios, out_dir: Path,
                        progress: bool = True, merge_into: bool = True) -> dict | None:
    """The agent beside the classical controllers; the report lands in ``out_dir``.

    ``merge_into``: ``out_dir`` holds other files (a run directory): the benchmark is
    written to a temporary folder inside it and its files are moved in one by one
    (``run_benchmark`` replaces its whole output folder).
    """
    bench = _benchmark_module()
    if bench is None:
        return None
    env_kwargs = dict(hp["env_kwargs"])
    policies = {agent_name: agent_policy}
    for name in BASELINES:
        try:
            policies[name] = bench.make_baseline(name, env_id, env_kwargs)
        except Exception as e:  # noqa: BLE001 - a missing baseline must not cost the agent's evaluation
            _warn(f"skipping baseline {name!r}: {type(e).__name__}: {e}")
    if any(s < cfg.EVAL_SEED_BASE for s in seeds):
        _warn(f"benchmark seeds below {cfg.EVAL_SEED_BASE} may overlap the training seeds")
    reference = "lead_pd" if "lead_pd" in policies else None
    print(f"benchmark: {', '.join(policies)} on {', '.join(scenarios)} x {len(seeds)} seeds "
          f"(lqr on observe='state': full-state feedback)", flush=True)
    target = Path(tempfile.mkdtemp(prefix=".benchmark-", dir=out_dir)) / "b" if merge_into else out_dir
    try:
        result = bench.run_benchmark(policies, env_id, env_kwargs, list(scenarios), list(seeds), target,
                                     reference=reference, progress=progress)
        if merge_into:
            for entry in target.iterdir():
                dest = out_dir / entry.name
                if dest.is_dir() and not dest.is_symlink():
                    shutil.rmtree(dest)
                os.replace(entry, dest)
    finally:
        if merge_into:
            shutil.rmtree(target.parent, ignore_errors=True)
    return result


def _print_summary(result: dict, agent_name: str):
    summ = result.get("summary", {})
    lines = []
    for ctrl, by_sc in summ.items():
        cells = []
        for sc, e in by_sc.items():
            wk = e.get("wk_rms_m_s2", {}).get("mean", float("nan"))
            cells.append(f"{sc} {wk:.3f}")
        mark = "*" if ctrl == agent_name else " "
        lines.append(f" {mark} {ctrl:>14}: " + ", ".join(cells))
    if lines:
        print("Wk-weighted RMS body acceleration [m/s^2], mean over seeds:")
        print("\n".join(lines))


# --------------------------------------------------------------------------- main


def _setup_torch(args):
    import torch

    torch.set_num_threads(int(args.threads))


def _eval_only(args, parser) -> int:
    model_path = Path(args.eval_only)
    if not model_path.is_file():
        raise CLIError(f"--eval-only: model file not found: {model_path}")
    files = companion_files(model_path)
    run_hp = None
    algo = args.algo
    env_id = None
    if files["run_json"].is_file() and files["config"].is_file():
        try:
            algo_r, env_id, _, run_hp = _read_run(files["run_dir"])
            algo = algo or algo_r
        except CLIError as e:
            _warn(f"{e}; using the defaults")
    if algo is None:
        try:
            algo = detect_algo(model_path)
        except ValueError as e:
            raise CLIError(f"--eval-only: {e}") from None
    env_id = resolve_env_id(args.env or env_id)
    try:
        hp = run_hp if run_hp is not None else cfg.load_hyperparams(algo, env_id, args.config)
        if run_hp is not None and args.config:
            hp = cfg.validate_hyperparams(algo, cfg.merge(hp, cfg.load_hyperparams(algo, env_id, args.config)))
    except (ValueError, FileNotFoundError) as e:
        raise CLIError(str(e)) from None
    hp["env_kwargs"] = complete_env_kwargs(hp["env_kwargs"])
    try:
        policy = load_policy(model_path, env_id=env_id, env_kwargs=hp["env_kwargs"], device=args.device, algo=algo,
                             hyperparams=hp, torch_threads=args.threads)
    except (FileNotFoundError, ValueError, OSError) as e:
        raise CLIError(f"--eval-only: {e}") from None
    # under --out (runs/), never beside the model: the shipped one lives in the package
    out = Path(args.out) / (args.name or f"eval_{files['run_dir'].name}_{model_path.stem}")
    seeds = args.eval_seeds or cfg.seed_list(hp["benchmark_seeds"])
    scenarios = args.scenarios or hp["benchmark_scenarios"]
    result = run_final_benchmark(algo + ("_residual" if hp["residual"] else ""), policy, env_id, hp, seeds,
                                 scenarios, out, progress=not args.no_progress, merge_into=False)
    if result is None:
        return 1
    _print_summary(result, algo)
    print(f"wrote {out / 'report.md'}, {out / 'metrics.json'}, {out / 'metrics.csv'}")
    return 0


def _train(args, parser) -> int:
    import stable_baselines3

    resume = args.resume is not None
    if resume:
        ckpt, run_dir = find_checkpoint(args.resume)
        algo, env_id, seed, hp = _read_run(run_dir)
        env_id = resolve_env_id(env_id)
        if args.algo and args.algo != algo:
            raise CLIError(f"--algo {args.algo} does not match the run's algorithm {algo} ({run_dir})")
        ignored = [f for f, v in (("--env", args.env), ("--n-envs", args.n_envs), ("--residual", args.residual),
                                  ("--config", args.config), ("--name", args.name)) if v]
        if ignored:
            _warn(f"--resume takes the run's own settings; ignoring {', '.join(ignored)}")
        if args.timesteps:
            hp["n_timesteps"] = int(args.timesteps)
    else:
        algo = args.algo or "sac"
        env_id = resolve_env_id(args.env)
        try:
            hp = cfg.load_hyperparams(algo, env_id, args.config, cli_overrides(args))
        except FileNotFoundError as e:
            raise CLIError(str(e)) from None
        except ValueError as e:
            raise CLIError(f"config: {e}") from None
        hp["env_kwargs"] = complete_env_kwargs(hp["env_kwargs"])
        seed = int(args.seed)
        if seed < 0 or seed + hp["n_envs"] > cfg.EVAL_SEED_BASE:
            raise CLIError(f"--seed must be in [0, {cfg.EVAL_SEED_BASE - hp['n_envs']}] so that the training seeds "
                           f"(seed .. seed+n_envs-1) stay below the evaluation seeds ({cfg.EVAL_SEED_BASE} up)")
        _probe_env(env_id, hp["env_kwargs"]).close()  # a clear error before anything is written
        name = args.name or f"{algo}_{env_short_name(env_id)}_{seed}"
        run_dir = _fresh_run_dir(Path(args.out), name)
        ckpt = None

    if not resume:
        _write_config(run_dir, algo, env_id, hp)
        _update_run_json(run_dir, algo=algo, env_id=env_id, seed=seed, name=run_dir.name, residual=hp["residual"],
                         created=datetime.datetime.now().isoformat(timespec="seconds"), argv=sys.argv[1:],
                         versions=_versions())
    ckpt_dir = run_dir / "checkpoints"

    if resume:
        files = companion_files(ckpt)
        try:
            model = load_model(ckpt, algo, device=args.device, for_training=True)
        except (FileNotFoundError, ValueError) as e:
            raise CLIError(f"--resume: {e}") from None
        # new seeds for the continued run (the first ones would replay the tracks already seen), still below
        # the evaluation seeds
        env_seed = (seed + int(model.num_timesteps)) % (cfg.EVAL_SEED_BASE - hp["n_envs"])
        venv = make_train_env(algo, env_id, hp, env_seed, vecnormalize_path=files["vecnormalize"]
                              if cfg.normalize_kwargs(hp) is not None else None)
        try:
            model.set_env(venv, force_reset=True)
        except ValueError as e:
            raise CLIError(f"--resume: {ckpt} does not fit the run's env: {e}") from None
        if getattr(model, "replay_buffer", None) is not None:
            if files["replay_buffer"].is_file():
                try:
                    model.load_replay_buffer(str(files["replay_buffer"]))
                except Exception as e:  # noqa: BLE001
                    raise CLIError(f"--resume: cannot load {files['replay_buffer']}: {type(e).__name__}: {e}") from None
            else:
                _warn(f"{files['replay_buffer']} not found: the replay buffer starts empty")
        print(f"resuming {run_dir} from {ckpt.name} at {model.num_timesteps} steps", flush=True)
    else:
        venv = make_train_env(algo, env_id, hp, seed)
        try:
            kwargs = cfg.algo_kwargs(algo, hp, n_actions=int(np.prod(venv.action_space.shape)))
            model = cfg.algo_class(algo)(hp["policy"], venv, seed=seed, device=args.device, verbose=args.verbose,
                                         tensorboard_log=str(run_dir / "tb"), **kwargs)
        except (TypeError, ValueError, AssertionError) as e:
            raise CLIError(f"config: cannot build {algo.upper()} from {run_dir / 'config.yml'}: {e}") from None
    model.tensorboard_log = str(run_dir / "tb")

    remaining = int(hp["n_timesteps"]) - int(model.num_timesteps)
    CheckpointEvery, EvalSummary, StopOnFlag, PinTorchThreads = _callbacks()
    flag = {"stop": False}
    callbacks = [StopOnFlag(flag)]
    if hp["checkpoint_freq"] > 0:
        callbacks.append(CheckpointEvery(hp["checkpoint_freq"], ckpt_dir))
    if hp["eval_freq"] > 0:
        bench = _benchmark_module()
        if bench is not None:
            base = None
            if hp["residual"]:
                from .residual import make_base_controller

                probe = _probe_env(env_id, hp["env_kwargs"])
                base = make_base_controller(hp["residual_base"], probe)
                probe.close()
            callbacks.append(EvalSummary(hp["eval_freq"], bench.evaluate_summary, env_id, hp,
                                         cfg.seed_list(hp["eval_seeds"]), hp["eval_scenarios"],
                                         run_dir / "evaluations.csv", base))

    callbacks.append(PinTorchThreads(args.threads))

    interrupted = False
    if remaining > 0:
        def on_sigint(signum, frame):
            flag["stop"] = True
            signal.signal(signal.SIGINT, signal.default_int_handler)  # a second Ctrl-C stops at once
            print("\ninterrupted: saving a checkpoint (Ctrl-C again to quit without one)", file=sys.stderr,
                  flush=True)

        previous = signal.signal(signal.SIGINT, on_sigint)
        progress = not args.no_progress
        if progress:
            try:
                import rich  # noqa: F401
                import tqdm  # noqa: F401
            except ImportError:
                _warn("tqdm and rich are needed for the progress bar; training without it")
                progress = False
        print(f"training {algo.upper()} on {env_id} for {remaining} steps "
              f"({hp['n_envs']} env{'s' if hp['n_envs'] > 1 else ''}{', residual' if hp['residual'] else ''}) "
              f"-> {run_dir}", flush=True)
        t0 = time.perf_counter()
        start_steps = int(model.num_timesteps)
        try:
            model.learn(total_timesteps=remaining, callback=callbacks, progress_bar=progress,
                        reset_num_timesteps=not resume, tb_log_name=algo.upper())
        finally:
            signal.signal(signal.SIGINT, previous)
        dt = time.perf_counter() - t0
        interrupted = flag["stop"]
        steps = int(model.num_timesteps) - start_steps
        print(f"trained {steps} steps in {dt:.0f} s ({steps / max(dt, 1e-9):.0f} steps/s)", flush=True)
        _update_run_json(run_dir, num_timesteps=int(model.num_timesteps), last_session_steps_per_s=steps / max(dt, 1e-9))
    else:
        print(f"{run_dir}: already at {model.num_timesteps} >= n_timesteps {hp['n_timesteps']} steps; "
              "nothing to train", flush=True)

    if interrupted:
        path = save_checkpoint(model, ckpt_dir, interrupted=True)
        print(f"saved {path} ({model.num_timesteps} steps); continue with: python train.py --resume {run_dir}",
              file=sys.stderr, flush=True)
        venv.close()
        return EXIT_INTERRUPTED

    if remaining > 0 and not (ckpt_dir / f"{CHECKPOINT_PREFIX}_{model.num_timesteps}_steps.zip").is_file():
        save_checkpoint(model, ckpt_dir)  # so that --resume of a finished run continues from its last step
    _atomic_save(model.save, run_dir / "model.zip")
    vn = model.get_vec_normalize_env()
    if vn is not None:
        _atomic_save(lambda p: vn.save(str(p)), run_dir / "vecnormalize.pkl")
    _update_run_json(run_dir, num_timesteps=int(model.num_timesteps), finished=True,
                     stable_baselines3=stable_baselines3.__version__)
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
        result = run_final_benchmark(agent, policy, env_id, hp, seeds, scenarios, run_dir,
                                     progress=not args.no_progress)
        if result is not None:
            _print_summary(result, agent)
            print(f"wrote {run_dir / 'report.md'}, {run_dir / 'metrics.json'}, {run_dir / 'metrics.csv'}")
    venv.close()
    return 0


def main(argv=None) -> int:
    """Entry point of ``train.py``; returns the exit status (errors: argparse-style message, status 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.eval_only and args.resume:
        parser.error("--eval-only and --resume exclude each other")
    warnings.filterwarnings("ignore", message=".*rich is experimental.*")
    try:
        _setup_torch(args)
        if args.eval_only:
            return _eval_only(args, parser)
        return _train(args, parser)
    except CLIError as e:
        parser.exit(e.code, f"{parser.prog}: error: {e}\n")
