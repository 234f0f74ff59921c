"""A new run, checked before anything is created: its settings, its env on a probe, its model.

Its settings (:func:`resolve_new_run`), the env and the residual base on a probe env
(:func:`check_run`), and the model itself (:func:`build_model`).

Every command-line and config value is checked for type and range by :mod:`agents.config`
(the message names the file or flag it came from, the key and the accepted range); what
only the libraries can judge (env arguments, policy arguments, the SB3 constructor) is
tried on a probe env and a model built before the run directory exists, so a run that
cannot start leaves nothing behind.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import config as cfg
from ..checks import show
from ..residual import make_base_controller
from .common import DEFAULT_ALGO, CLIError, warn
from .envs import (OVERRIDE_FLAGS, probe_env, cli_overrides, complete_env_kwargs, env_short_name, make_train_env,
                   resolve_env_id)


@dataclasses.dataclass
class RunSettings:
    algo: str
    env_id: str
    hp: dict
    sources: dict  # key -> the file or flag it came from
    seed: int
    name: str

    @property
    def training_seeds(self) -> list[int] | None:
        """The seeds the training envs are reset with (env i: seed + i); None for a mixture of conditions,
        whose groups draw their seeds anywhere below 1,000,000 (agents.conditions.TRAINING_SEED_LIMIT)."""
        if self.hp.get("conditions"):
            return None
        return list(range(self.seed, self.seed + int(self.hp["n_envs"])))


def where(sources: dict, *keys: str) -> str:
    """The files / flags that set ``keys`` (prefix ``env_kwargs.`` included), comma-separated."""
    found = []
    for k, src in sources.items():
        if any(k == key or k.startswith(key + ".") for key in keys) and src not in found:
            found.append(src)
    return ", ".join(found)


def check_name(name: str) -> str:
    """``--name``: a plain directory name (no separator, not hidden, at most 200 bytes: with ``_2`` etc. it must
    still fit the file system's 255)."""
    if not name or name in (".", "..") or "/" in name or "\\" in name or name.startswith(".") or "\0" in name:
        raise CLIError(f"--name: expected a plain directory name (no '/', not starting with '.'), got {show(name)}")
    size = len(name.encode("utf-8", "surrogateescape"))
    if size > 200:
        raise CLIError(f"--name: expected a directory name of at most 200 bytes, got {size} bytes")
    return name


def resolve_new_run(args) -> RunSettings:
    """The settings of a new run from the command line (raises :class:`CLIError`)."""
    algo = args.algo or DEFAULT_ALGO
    env_id = resolve_env_id(args.env)
    try:
        hp, sources = cfg.load_hyperparams(algo, env_id, args.config, cli_overrides(args), OVERRIDE_FLAGS,
                                           return_sources=True)
    except (FileNotFoundError, ValueError) as e:
        raise CLIError(str(e)) from None
    hp["env_kwargs"] = complete_env_kwargs(hp["env_kwargs"])
    seed = int(args.seed)
    if seed < 0 or seed + hp["n_envs"] > cfg.EVAL_SEED_BASE:
        raise CLIError(f"--seed: expected an integer in [0, {cfg.EVAL_SEED_BASE - hp['n_envs']}] so that the "
                       f"training seeds (seed .. seed+n_envs-1) stay below the evaluation seeds "
                       f"({cfg.EVAL_SEED_BASE} up), got {seed}")
    name = check_name(args.name or f"{algo}_{env_short_name(env_id)}_{seed}")
    return RunSettings(algo, env_id, hp, sources, seed, name)


def check_run(s: RunSettings, benchmark_seeds=None) -> None:
    """The env arguments and the residual base on a probe env; warnings for settings that waste a run."""
    hp = s.hp
    probe = probe_env(s.env_id, hp["env_kwargs"], where(s.sources, "env_kwargs"))
    try:
        if hp["residual"]:
            try:
                make_base_controller(hp["residual_base"], probe)
            except Exception as e:  # noqa: BLE001 - unknown controller name, or one that does not fit the env
                src = where(s.sources, "residual_base") or cfg.default_file_label(s.algo)
                raise CLIError(f"{src}: residual_base: cannot build {hp['residual_base']!r} on {s.env_id}: "
                               f"{type(e).__name__}: {e}") from None
    finally:
        probe.close()
    if hp.get("conditions"):
        # every training condition over env_kwargs builds, with the same spaces (else the mixture fails mid-run)
        src = where(s.sources, "conditions") or cfg.default_file_label(s.algo)
        spaces = None
        for k, cond in enumerate(hp["conditions"]):
            env = probe_env(s.env_id, {**hp["env_kwargs"], **cond}, f"{src}: conditions[{k}]")
            try:
                sp = (env.observation_space.shape, env.action_space.shape)
            finally:
                env.close()
            if spaces is not None and sp != spaces:
                raise CLIError(f"{src}: conditions[{k}] {cond!r} gives observation/action shapes {sp}, the first "
                               f"condition {spaces}: a mixture needs the same observation in every condition")
            spaces = sp
    if hp.get("benchmark_suite"):
        from hyperloop_env.benchmark.suite import SuiteError, load_suite

        src = where(s.sources, "benchmark_suite") or cfg.default_file_label(s.algo)
        try:
            suite = load_suite(hp["benchmark_suite"])
        except SuiteError as e:
            raise CLIError(f"{src}: benchmark_suite: {e}") from None
        if suite.env_id != s.env_id:
            raise CLIError(f"{src}: benchmark_suite {hp['benchmark_suite']!r} runs on {suite.env_id}, this run trains "
                           f"on {s.env_id}")
    if s.algo in ("sac", "td3") and hp.get("learning_starts", 100) >= hp["n_timesteps"]:
        warn(f"learning_starts {hp.get('learning_starts')} >= n_timesteps {hp['n_timesteps']}: "
              f"{s.algo.upper()} will collect random actions only and never update its networks")
    train = set(s.training_seeds or ())  # a mixture draws below 1,000,000, which the evaluation seeds are not
    for what, seeds in (("eval_seeds (in-training evaluation)", cfg.seed_list(hp["eval_seeds"])),
                        ("benchmark seeds", benchmark_seeds or cfg.seed_list(hp["benchmark_seeds"]))):
        overlap = sorted(train & set(seeds))
        if overlap:
            warn(f"{what} {overlap} are training seeds too: those episodes are not held out")


def build_model(s: RunSettings, device: str = "cpu", verbose: int = 0, env_seed: int | None = None,
                vecnormalize_path=None):
    """(training VecEnv, new SB3 model); a :class:`CLIError` naming the config files if SB3 refuses them."""
    venv = make_train_env(s.algo, s.env_id, s.hp, s.seed if env_seed is None else env_seed,
                          vecnormalize_path=vecnormalize_path)
    try:
        kwargs = cfg.algo_kwargs(s.algo, s.hp, n_actions=int(np.prod(venv.action_space.shape)))
        model = cfg.algo_class(s.algo)(s.hp["policy"], venv, seed=s.seed, device=device, verbose=verbose, **kwargs)
    except Exception as e:  # noqa: BLE001 - SB3 and torch raise all kinds for arguments they cannot use
        venv.close()
        ctor = sorted(cfg.constructor_args(s.algo) & set(s.hp))
        src = where(s.sources, *ctor, "policy") or cfg.default_file_label(s.algo)
        raise CLIError(f"{src}: cannot build {s.algo.upper()} from these hyperparameters: "
                       f"{type(e).__name__}: {e}") from None
    return venv, model


def probe_model(s: RunSettings, device: str = "cpu") -> None:
    """Build the env and the model once and throw them away (a sweep checks each algorithm's config so)."""
    venv, _ = build_model(s, device)
    venv.close()
