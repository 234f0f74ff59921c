"""Planning a sweep: its argument types, the ``train.py`` arguments its trials share, one trial.

The argument types (algorithms, training seeds, counts, seconds), the ``train.py`` arguments
every trial shares (:func:`shared_train_args`, checked once by :func:`check_train_args`), the
test hook's failures (:func:`parse_fail_spec`), one trial (:class:`TrialSpec`, :func:`trial_name`,
:func:`is_complete`) and the errors."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from ..checks import show
from ..config import ALGOS, EVAL_SEED_BASE
from ..train.cli import check_device, seed_count_of
from ..train.cli import build_parser as train_parser
from ..train.common import CLIError as TrainCLIError
from ..train.prepare import check_run, probe_model, resolve_new_run


FAIL_ENV = "HYPERLOOP_SWEEP_FAIL"
DONE = "done.json"


class CLIError(Exception):
    """A user error: printed argparse-style, exit status 2."""


class TrialError(Exception):
    """A trial that did not produce a complete run (its message holds the end of the trial's log)."""


# --------------------------------------------------------------------------- arguments


def parse_algos(text: str) -> list[str]:
    """Comma-separated algorithm names (of :data:`agents.config.ALGOS`), as a list without repeats."""
    algos = list(dict.fromkeys(a.strip().lower() for a in text.split(",") if a.strip()))
    bad = [a for a in algos if a not in ALGOS]
    if bad or not algos:
        raise argparse.ArgumentTypeError(f"unknown algorithm(s) {bad or text!r}; choose from {', '.join(ALGOS)}")
    return algos


#: the most training seeds of a sweep (each one is a whole training run per algorithm)
MAX_SWEEP_SEEDS = 1000
#: the most attempts after a failure (each one runs the trial again)
MAX_RETRIES = 100


def parse_train_seeds(text: str) -> list[int]:
    """``N`` (seeds 0..N-1), ``A-B`` or ``A,B,C``; all in [0, 1_000_000), at most :data:`MAX_SWEEP_SEEDS`."""
    from hyperloop_env.metrics.evaluation import parse_seed_spec

    n = seed_count_of(text)
    if n is not None and n > MAX_SWEEP_SEEDS:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_SWEEP_SEEDS} training seeds, got {show(text)} "
                                         f"({n} seeds)")
    try:
        spec = parse_seed_spec(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N (seeds 0..N-1), A-B or A,B,C, got {show(text)}") from None
    if isinstance(spec, int) and spec > MAX_SWEEP_SEEDS:
        raise argparse.ArgumentTypeError(f"expected a count of at most {MAX_SWEEP_SEEDS} training seeds, got "
                                         f"{show(text)}")
    seeds = spec if isinstance(spec, list) else list(range(spec))
    seeds = list(dict.fromkeys(seeds))
    if not seeds:
        raise argparse.ArgumentTypeError(f"expected at least one training seed, got {show(text)} (N is a count: "
                                         "'1' is seed 0)")
    bad = [s for s in seeds if not 0 <= s < EVAL_SEED_BASE]
    if bad:
        raise argparse.ArgumentTypeError(f"training seeds must be in [0, {EVAL_SEED_BASE}), got {show(bad or text)}")
    return seeds


def count_at_least(minimum: int, maximum: int | None = None):
    """An argparse type: an integer >= ``minimum`` (and <= ``maximum``)."""
    expected = f"an integer >= {minimum}" + (f" and <= {maximum}" if maximum is not None else "")

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {show(text)}") from None
        if v < minimum or (maximum is not None and v > maximum):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {show(text)}")
        return v

    return parse


def parse_seconds(text: str) -> float:
    """A positive, finite number of seconds."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return v


def shared_train_args(args, env_id: str) -> list[str]:
    """The train.py arguments every trial shares (the trial adds --algo, --seed, --out, --name)."""
    out = ["--no-progress", "--env", env_id, "--threads", str(args.threads), "--device", args.device]
    if args.timesteps is not None:
        out += ["--timesteps", str(args.timesteps)]
    if args.config is not None:
        out += ["--config", str(Path(args.config).resolve())]
    if args.env_kwargs is not None:
        out += ["--env-kwargs", str(args.env_kwargs)]
    if args.n_envs is not None:
        out += ["--n-envs", str(args.n_envs)]
    if args.residual:
        out.append("--residual")
    if args.eval_seeds is not None:
        out += ["--eval-seeds", str(args.eval_seeds)]
    if args.scenarios is not None:
        out += ["--scenarios", str(args.scenarios)]
    if args.no_benchmark:
        out.append("--no-benchmark")
    return out


def check_train_args(train_args: list[str], algos: list[str]):
    """Check each trial's command line as train.py would, here and now: train.py's own parser, the
    hyperparameters (type and range of every value), the env on a probe and the model built once per
    algorithm. A typo fails once, before any trial starts, not once per trial and attempt."""
    tp = train_parser()

    def error(message):
        raise CLIError(f"train.py argument: {message}")

    tp.error = error
    for algo in algos:
        a = tp.parse_args([*train_args, "--algo", algo, "--seed", "0"])
        try:
            a.device = check_device(a.device)  # the trials' --device, refused here once if torch cannot use it
        except TrainCLIError as e:
            raise CLIError(str(e)) from None
        try:
            s = resolve_new_run(a)
            check_run(s, a.eval_seeds)
            probe_model(s, a.device)
        except TrainCLIError as e:
            raise CLIError(f"{algo}: {e}") from None


def parse_fail_spec(text: str | None) -> dict[tuple[str, int], float]:
    """``HYPERLOOP_SWEEP_FAIL``: ``algo:seed[:attempts]`` entries, comma-separated -> failing attempts."""
    out = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        parts = item.strip().split(":")
        try:
            algo, seed = parts[0].lower(), int(parts[1])
            n = int(parts[2]) if len(parts) > 2 else math.inf
        except (IndexError, ValueError):
            raise CLIError(f"{FAIL_ENV}: expected algo:seed[:attempts] entries, got {item!r}") from None
        out[(algo, seed)] = n
    return out


# --------------------------------------------------------------------------- one trial


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """One (algo, seed) attempt, as sent to a worker (plain data: picklable)."""

    algo: str
    seed: int
    sweep_dir: str
    train_args: tuple
    threads: int = 1
    cpus: int = 1
    attempt: int = 1
    timeout_s: float | None = None
    inject_failure: bool = False

    @property
    def name(self) -> str:
        return trial_name(self.algo, self.seed)

    @property
    def run_dir(self) -> Path:
        return Path(self.sweep_dir) / "runs" / self.name


def trial_name(algo: str, seed: int) -> str:
    return f"{algo}_seed{seed}"


def is_complete(run_dir: Path) -> bool:
    """A trial's run directory is complete once :func:`run_trial` wrote ``done.json`` into it (its last step)."""
    return (Path(run_dir) / DONE).is_file()

