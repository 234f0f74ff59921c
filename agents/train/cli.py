"""``train.py``'s command line: the argument types, :func:`build_parser` and :func:`main`.

:func:`main` runs :func:`agents.train.evaluation.run_eval_only` or :func:`agents.train.training.run_training`.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings

from hyperloop_env.utils.outdir import HELP_TEXT as _OUT_HELP
from hyperloop_env.utils.outdir import OutputDirError

from .. import config as cfg
from ..checks import MAX_EVAL_SEEDS, MAX_SEED, show
from .common import DEFAULT_ENV, EXIT_INTERRUPTED, CLIError
from .evaluation import run_eval_only
from .training import run_training


# --------------------------------------------------------------------------- arguments


class SeedList(list):
    """The seeds of ``--eval-seeds``, and how its text was read (``how``: "count", "one seed" or "list")."""

    def __init__(self, seeds, how: str, text: str):
        super().__init__(seeds)
        self.how, self.text = how, text

    def describe(self) -> str:
        """One line saying how ``--eval-seeds`` was read."""
        if self.how == "one seed":
            return (f"--eval-seeds {self.text}: read as the one seed {self[0]} (a number >= {cfg.EVAL_SEED_BASE:_} "
                    f"is a seed; a count N < {cfg.EVAL_SEED_BASE:_} means N seeds from {cfg.EVAL_SEED_BASE:_})")
        if self.how == "count":
            return f"--eval-seeds {self.text}: read as a count: {len(self)} seeds, {self[0]} .. {self[-1]}"
        return f"--eval-seeds {self.text}: {len(self)} seed(s)"


def seed_count_of(text: str) -> int | None:
    """How many seeds ``A-B`` / ``A,B,C`` names, without building the list (None: not that form)."""
    text = text.strip()
    if "," in text:
        return sum(1 for part in text.split(",") if part.strip())
    if "-" in text[1:]:
        a, b = text.split("-", 1)
        try:
            return int(b) - int(a) + 1
        except ValueError:
            return None
    return None


def parse_seeds(text: str) -> list[int]:
    """``N`` (a count: N seeds from 1_000_000, N <= :data:`agents.checks.MAX_EVAL_SEEDS`; a number >= 1_000_000
    is that one seed), ``A-B`` or ``A,B,C`` (seeds in [0, :data:`agents.checks.MAX_SEED`]), as a :class:`SeedList`."""
    from hyperloop_env.metrics.evaluation import parse_seed_spec

    grammar = "N (a count < 1000000), S (one seed >= 1000000), A-B or A,B,C (integer seeds)"
    n = seed_count_of(text)
    if n is not None and n > MAX_EVAL_SEEDS:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_EVAL_SEEDS} seeds, got {show(text)} ({n} seeds)")
    try:
        spec = parse_seed_spec(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {grammar}, got {show(text)}") from None
    if isinstance(spec, list):
        bad = [s for s in spec if not 0 <= s <= MAX_SEED]
        if bad or not spec:
            raise argparse.ArgumentTypeError(f"expected seeds in [0, {MAX_SEED}], got {show(bad or text)}")
        return SeedList(spec, "list", text.strip())
    if spec >= cfg.EVAL_SEED_BASE:
        if spec > MAX_SEED:
            raise argparse.ArgumentTypeError(f"expected a seed <= {MAX_SEED}, got {show(text)}")
        return SeedList([spec], "one seed", text.strip())
    if spec > MAX_EVAL_SEEDS:
        raise argparse.ArgumentTypeError(f"expected a count of at most {MAX_EVAL_SEEDS} seeds (or one seed >= "
                                         f"{cfg.EVAL_SEED_BASE}), got {show(text)}")
    return SeedList(cfg.seed_list(spec), "count", text.strip())


def parse_scenarios(text: str) -> list[str]:
    """Comma-separated scenario names (of :data:`hyperloop_env.envs.core.SCENARIOS`), as a list."""
    from hyperloop_env.envs.core import SCENARIOS

    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in names if s not in SCENARIOS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown scenario(s) {bad or text!r}; choose from {', '.join(SCENARIOS)}")
    return names


def positive_int(text: str) -> int:
    """An integer >= 1 (``1e5`` accepted: float notation of an integer)."""
    try:
        v = float(text) if "e" in text.lower() else int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {show(text)}") from None
    if isinstance(v, float):
        if not (math.isfinite(v) and v == int(v)):
            raise argparse.ArgumentTypeError(f"expected a positive integer, got {show(text)}")
        v = int(v)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {show(text)}")
    return v


#: the most torch threads a run asks for (torch starts them all; these small networks run fastest on 1)
MAX_THREADS = 1024


def thread_count(text: str) -> int:
    """``--threads``: an integer in [1, :data:`MAX_THREADS`]."""
    v = positive_int(text)
    if v > MAX_THREADS:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_THREADS} threads, got {show(text)}")
    return v


EPILOG = ("Output: a new run writes a new directory <out>/<name> (or <name>_2, _3, ... when that one holds "
          "something); --resume continues in the run's own directory; --eval-only writes a new directory "
          "under --out. " + _OUT_HELP + " SIGINT (Ctrl-C) and SIGTERM stop training with a checkpoint "
          f"(exit status {EXIT_INTERRUPTED}); a second one stops at once.")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py",
        description="Train an SB3 agent (SAC, PPO, TD3) on a hyperloop_env task, then benchmark it against the "
                    "classical controllers. Hyperparameters: agents/hyperparams/<algo>.yml, keyed by env id.",
        epilog=EPILOG,
    )
    r = p.add_argument_group("one run")
    r.add_argument("--algo", choices=cfg.ALGOS, default=None,
                   help="algorithm (default ppo: the residual on LQG over the standard suite's conditions, "
                        "agents/hyperparams/ppo.yml); several, comma-separated (sac,ppo), make a sweep")
    r.add_argument("--env", default=None, help=f"env id (default {DEFAULT_ENV})")
    r.add_argument("--timesteps", type=positive_int, default=None, help="total env steps (overrides n_timesteps)")
    r.add_argument("--seed", type=int, default=0, help="training seed (the envs use seed .. seed+n_envs-1, "
                                                        "all below 1_000_000)")
    r.add_argument("--n-envs", type=positive_int, default=None,
                   help="parallel envs (PPO: the native batched vector env when > 1; SAC/TD3: DummyVecEnv copies)")
    r.add_argument("--residual", action="store_true", help="train a residual on the lead_pd controller")
    r.add_argument("--config", default=None, metavar="PATH", help="YAML overriding the default hyperparameters")
    r.add_argument("--env-kwargs", default=None, metavar="JSON",
                   help="env arguments on top of the config's env_kwargs, e.g. '{\"episode_s\": 1.0}'")
    r.add_argument("--resume", default=None, metavar="PATH",
                   help="continue a run: its directory (the newest complete checkpoint) or a checkpoint zip")
    r.add_argument("--device", default="cpu",
                   help="torch device: cpu (the default: small MLPs run faster there), cuda, cuda:N, mps, or auto "
                        "(cuda when torch sees a GPU, else cpu); a device torch cannot use here is an error")
    r.add_argument("--threads", type=thread_count, default=1,
                   help=f"torch CPU threads (default 1: fastest for these small networks; at most {MAX_THREADS})")
    r.add_argument("--verbose", type=int, choices=(0, 1, 2), default=0, help="SB3 verbosity")
    r.add_argument("--no-progress", action="store_true", help="no progress bars")
    o = p.add_argument_group("output")
    o.add_argument("--out", default="runs", help="parent folder of the run directory (default runs/)")
    o.add_argument("--name", default=None, help="run name (default {algo}_{env}_{seed})")
    o.add_argument("--overwrite", action="store_true",
                   help="--eval-only: write into a directory another command wrote (a run directory), replacing "
                        "only the files its manifest lists. " + _OUT_HELP)
    b = p.add_argument_group("benchmark")
    b.add_argument("--eval-only", default=None, metavar="MODEL",
                   help="benchmark a saved model zip (with its vecnormalize.pkl) into a new directory under --out "
                        "(default eval_<run>_<model>), and do not train")
    b.add_argument("--without-normalization", action="store_true",
                   help="--eval-only: the model was trained without VecNormalize; evaluate it although no "
                        "vecnormalize.pkl lies beside it (otherwise a missing file is an error)")
    b.add_argument("--eval-seeds", type=parse_seeds, default=None,
                   help="final benchmark seeds: N (N seeds from 1_000_000), one seed S >= 1_000_000, A-B or "
                        f"A,B,C (default benchmark_seeds; at most {MAX_EVAL_SEEDS} seeds, each in [0, {MAX_SEED}]; "
                        "the run prints how it read them)")
    b.add_argument("--scenarios", type=parse_scenarios, default=None,
                   help="final benchmark scenarios, comma-separated (default benchmark_scenarios)")
    b.add_argument("--no-benchmark", action="store_true", help="skip the final benchmark")
    return p


# --------------------------------------------------------------------------- main


def check_device(text: str) -> str:
    """``--device``: ``auto`` (cuda if torch sees a GPU, else cpu), ``cpu``, ``cuda``, ``cuda:N`` or ``mps``, refused
    (:class:`CLIError` naming the device and what this machine has) when torch cannot use it: SB3 would train on
    the CPU without saying so. Returns the device the run uses."""
    import torch

    have = ["cpu"] + ([f"cuda (cuda:0 .. cuda:{torch.cuda.device_count() - 1})"] if torch.cuda.is_available()
                      else []) + (["mps"] if getattr(torch.backends, "mps", None) and torch.backends.mps.is_available()
                                  else [])
    if text == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    try:
        device = torch.device(text)
    except (RuntimeError, ValueError, TypeError) as e:
        raise CLIError(f"--device: expected auto, cpu, cuda, cuda:N or mps, got {show(text)} ({e})") from None
    if device.type == "cpu":
        return text
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise CLIError(f"--device: {text!r} asked for, but torch sees no CUDA GPU here (available: "
                           f"{', '.join(have)}; --device auto takes a GPU when there is one)")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise CLIError(f"--device: {text!r} asked for, but this machine has {torch.cuda.device_count()} CUDA "
                           f"GPU(s) (available: {', '.join(have)})")
        return text
    if device.type == "mps":
        if "mps" not in have:
            raise CLIError(f"--device: {text!r} asked for, but torch sees no MPS device here (available: "
                           f"{', '.join(have)})")
        return text
    raise CLIError(f"--device: expected auto, cpu, cuda, cuda:N or mps, got {show(text)} (Stable-Baselines3 "
                   f"trains on those; available here: {', '.join(have)})")


def _setup_torch(args):
    import torch

    given = args.device
    args.device = check_device(given)
    if given == "auto":
        print(f"--device auto: using {args.device}", flush=True)
    torch.set_num_threads(int(args.threads))


def main(argv=None) -> int:
    """Entry point of ``train.py``; returns the exit status (errors: argparse-style message, status 2)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.eval_only and args.resume:
        parser.error("--eval-only and --resume exclude each other")
    if args.without_normalization and not args.eval_only:
        parser.error("--without-normalization applies to --eval-only (a training run writes its own statistics)")
    if args.overwrite and not args.eval_only:
        parser.error("--overwrite applies to --eval-only's directory: a new run never replaces an earlier one (it "
                     "writes <name>_2), and --resume continues in its own directory")
    warnings.filterwarnings("ignore", message=".*rich is experimental.*")
    try:
        _setup_torch(args)
        if isinstance(args.eval_seeds, SeedList):
            if not args.no_benchmark:
                print(args.eval_seeds.describe(), flush=True)
            args.eval_seeds = list(args.eval_seeds)  # plain data from here on (written to JSON and YAML)
        if args.eval_only:
            return run_eval_only(args)
        return run_training(args)
    except CLIError as e:
        parser.exit(e.code, f"{parser.prog}: error: {e}\n")
    except OutputDirError as e:
        parser.exit(2, f"{parser.prog}: error: {e}\n")
    except KeyboardInterrupt:
        print(f"{parser.prog}: interrupted again: stopped without a checkpoint (the newest complete one is kept)",
              file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
