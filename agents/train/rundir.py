"""The run directory: an :class:`~hyperloop_env.utils.outdir.OutputDir` of tool ``"train"``.

* A new run writes a new directory (:func:`open_new_run`): ``<out>/<name>``, or ``<name>_2``,
  ``<name>_3``, ... when that one holds something (today's naming); never an existing run's.
* ``--resume`` reopens the run's own directory (:func:`open_run`), refused unless its
  manifest says ``train``. A run directory written before train.py kept manifests is
  adopted: its train.py files are listed in a new manifest, nothing else is.
* Everything the run writes is recorded in the manifest: ``config.yml``, ``run.json``,
  ``evaluations.csv``, the checkpoints, the TensorBoard files, ``model.zip``,
  ``vecnormalize.pkl`` and the final benchmark (staged by ``run_benchmark``).
* The lock of the directory is held while the run writes, so a second writer (a second
  ``--resume``, an ``--eval-only`` into it) fails at once, naming the first.

Also here: ``config.yml`` and ``run.json`` (:func:`write_config`, :func:`update_run_json`; ``run.json``
holds the run's training distribution, :mod:`agents.distribution`),
reading a run back (:func:`read_run`) and the checkpoint named by ``--resume`` (:func:`find_checkpoint`).
"""

from __future__ import annotations

import contextlib
import datetime
import json
import sys
from pathlib import Path

import hyperloop_env
from hyperloop_env.utils.io import read_json
from hyperloop_env.utils.outdir import LOCK_NAME, MANIFEST_NAME, OutputDir, OutputDirError, read_manifest

from .. import config as cfg
from .. import distribution
from ..policy import run_dir_of
from .checkpoints import FORMAT, STATE_JSON, atomic_write_text, scan
from .common import CHECKPOINT_PREFIX, CLIError, warn

TOOL = "train"


# --------------------------------------------------------------------------- the output directory


def seed_facts(eval_seeds, training_seeds: list[int] | None, complete: bool = True) -> dict:
    """Whether ``eval_seeds`` are disjoint from ``training_seeds`` (None: not known).

    ``complete=False``: ``training_seeds`` may miss some (a run resumed by an earlier
    train.py drew new seeds below 1_000_000 it did not record), so only an overlap or
    seeds all >= 1_000_000 decide.
    """
    eval_seeds = [int(s) for s in eval_seeds]
    if training_seeds is None:
        return {"training_seeds": None, "seeds_disjoint_from_training": None, "seeds_overlapping_training": []}
    overlap = sorted(set(eval_seeds) & set(int(s) for s in training_seeds))
    if overlap:
        disjoint = False
    elif complete or all(s >= cfg.EVAL_SEED_BASE for s in eval_seeds):
        disjoint = True
    else:
        disjoint = None
    return {"training_seeds": sorted(set(int(s) for s in training_seeds)), "seeds_disjoint_from_training": disjoint,
            "seeds_overlapping_training": overlap}


def training_seeds_of(meta: dict, n_envs: int) -> tuple[list[int] | None, bool]:
    """(training seeds, complete?) of a run from its run.json."""
    if isinstance(meta.get("training_seeds"), list):
        return [int(s) for s in meta["training_seeds"]], True
    if "seed" in meta:
        seed = int(meta["seed"])
        return list(range(seed, seed + int(n_envs))), False
    return None, False


def _adopt_legacy(run_dir: Path) -> None:
    """List the train.py files of a run directory written before manifests in a new manifest.

    Only names train.py writes are listed (so only those can ever be replaced); anything
    else in the directory stays unlisted and untouched.
    """
    listed = []
    fixed = {"model.zip", "vecnormalize.pkl", "config.yml", "run.json", "evaluations.csv", "metrics.json",
             "metrics.csv", "report.md"}
    for p in sorted(run_dir.rglob("*")):
        if not p.is_file():
            continue
        rel = p.relative_to(run_dir)
        top = rel.parts[0]
        if (len(rel.parts) == 1 and top in fixed) or top in ("tb", "figures") or (
                top == "checkpoints" and len(rel.parts) == 2
                and (rel.name.startswith(CHECKPOINT_PREFIX + "_") or rel.name == STATE_JSON)):
            listed.append(str(rel))
    write_adopted_manifest(run_dir, TOOL, listed, "train.py")


def write_adopted_manifest(path: Path, tool: str, files: list[str], who: str) -> None:
    """A manifest for a directory ``who`` wrote before it kept one, listing ``files`` (its own, by name).

    The manifest's format is :mod:`hyperloop_env.utils.outdir`'s; ``"adopted"`` marks it, so a
    run's unmarked checkpoints are not taken for the remains of an interrupted write.
    """
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    atomic_write_text(Path(path) / MANIFEST_NAME, json.dumps(
        {"tool": tool, "created": now, "updated": now, "files": sorted(files),
         "adopted": f"listed by {who}: this directory was written before {who} kept a manifest"}, indent=1))
    print(f"note: {path} was written before {who} kept a manifest of its files; listed its {len(files)} "
          f"files of {who} in {MANIFEST_NAME} (nothing else there will ever be replaced)", flush=True)


def check_run_dir(run_dir: Path, overwrite: bool = False) -> None:
    """``run_dir`` can be reopened by ``--resume`` (raises :class:`CLIError`; changes nothing)."""
    manifest = read_manifest(run_dir)
    if manifest is None:
        return  # a run written before manifests: adopted by open_run (read_run has checked it is one)
    try:
        OutputDir(run_dir, TOOL, overwrite=overwrite, resume=True).check()
    except OutputDirError as e:
        raise CLIError(f"--resume: {e}") from None


@contextlib.contextmanager
def open_run(run_dir: Path, overwrite: bool = False):
    """The run directory of ``--resume``, locked (see the module docstring)."""
    run_dir = Path(run_dir)
    check_run_dir(run_dir, overwrite)
    if read_manifest(run_dir) is None:
        _adopt_legacy(run_dir)
    with OutputDir(run_dir, TOOL, overwrite=overwrite, resume=True) as od:
        yield od


def _holds_something(p: Path) -> bool:
    if not p.exists() and not p.is_symlink():
        return False
    if not p.is_dir():
        return True
    return any(e.name != LOCK_NAME for e in p.iterdir())


def next_run_dir(out: Path, name: str) -> Path:
    """``out/name``, or the first ``out/name_<k>`` (k = 2, 3, ...) that does not hold anything. No side effects."""
    run, k = out / name, 1
    while _holds_something(run):
        k += 1
        run = out / f"{name}_{k}"
    return run


def _describe_earlier(run: Path) -> str:
    manifest = read_manifest(run) if run.is_dir() else None
    if manifest is None or manifest.get("tool") != TOOL:
        what = "is a file" if run.is_file() else "holds files train.py did not write"
        return f"{run} {what}"
    try:
        meta = json.loads((run / "run.json").read_text())
    except (OSError, ValueError):
        meta = {}
    s = scan(run / "checkpoints")
    if meta.get("finished"):
        state = f"a finished run ({meta.get('num_timesteps')} steps); train it further with --resume {run} --timesteps N"
    elif s.complete:
        state = f"a run with a checkpoint at {s.complete[-1].steps} steps; continue it with --resume {run}"
    else:
        state = f"a run that stopped before its first checkpoint; start it again with --resume {run}"
    return f"{run} holds {state}"


@contextlib.contextmanager
def open_new_run(out: Path, name: str):
    """A new run directory under ``out``, locked, yielded as an :class:`OutputDir`.

    ``out/name`` if it does not hold anything, else the next free ``name_<k>``; a
    candidate another writer grabs meanwhile is skipped. Removed again on the way out
    if nothing was recorded in it (a run that failed before writing anything).
    """
    out = Path(out)
    first = out / name
    k = 1
    while True:
        run = first if k == 1 else out / f"{name}_{k}"
        k += 1
        if _holds_something(run):
            continue
        od = OutputDir(run, TOOL)
        try:
            od.__enter__()
        except OutputDirError as e:
            if run.is_dir() and "being written by" in str(e):
                continue  # another run took this name a moment ago
            raise CLIError(str(e)) from None
        if any(e.name != LOCK_NAME for e in run.iterdir()):  # filled between the look and the lock
            od.__exit__(None, None, None)
            continue
        break
    if run != first:
        warn(f"{_describe_earlier(first)}; writing this run to {run}")
    try:
        yield od
    except BaseException:
        od.__exit__(*sys.exc_info())
        raise
    else:
        od.__exit__(None, None, None)


def check_new_run(out: Path, name: str) -> Path:
    """The directory a new run would write (raises :class:`CLIError` if it cannot be created). No side effects."""
    run = next_run_dir(Path(out), name)
    try:
        OutputDir(run, TOOL).check()
    except OutputDirError as e:
        raise CLIError(str(e)) from None
    return run


def record_tree(od: OutputDir, sub: str) -> None:
    """Record every file under ``od.path / sub`` (TensorBoard's event files, whose names SB3 chooses)."""
    root = od.path / sub
    if root.is_dir():
        files = [str(p.relative_to(od.path)) for p in root.rglob("*") if p.is_file()]
        new = [f for f in files if f not in od.listed()]
        if new:
            od.record(new)


# --------------------------------------------------------------------------- config.yml, run.json


def write_config(od: OutputDir, algo: str, env_id: str, hp: dict):
    """``config.yml`` (the resolved hyperparameters), and in ``run.json`` the training distribution they make."""
    import yaml

    run_dir = od.path
    header = (f"# Resolved {algo} hyperparameters of this run (defaults + --config + flags).\n"
              f"# Reuse with: python train.py --algo {algo} --env {env_id} --config {run_dir / 'config.yml'}\n")
    od.claim("config.yml")
    atomic_write_text(run_dir / "config.yml", header + yaml.safe_dump({env_id: hp}, sort_keys=False))
    update_run_json(od, training_distribution=_training_distribution(env_id, hp))


def _training_distribution(env_id: str, hp: dict) -> dict:
    """The run's :func:`agents.distribution.training_distribution` (warned and recorded as unknown if unreadable)."""
    try:
        return distribution.training_distribution(env_id, hp)
    except ValueError as e:  # the hyperparameters were checked already: a record must not stop the run
        warn(f"cannot record the training distribution in run.json: {e}")
        return distribution.unknown_distribution(f"train.py could not record it: {e}")


def versions() -> dict:
    """The versions of hyperloop_env, SB3, torch, gymnasium and Python (what ``run.json`` records)."""
    import gymnasium
    import stable_baselines3
    import torch

    return {"hyperloop_env": hyperloop_env.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "python": sys.version.split()[0]}


def read_json_object(path: Path) -> dict:
    """The JSON object in ``path`` (``run.json``): {} when it is missing, unreadable or not an object."""
    data = read_json(path)
    return data if isinstance(data, dict) else {}


def update_run_json(od_or_dir, **fields):
    """Set ``fields`` in ``run.json`` (of an :class:`OutputDir`, which claims it, or a directory); the new content."""
    run_dir = od_or_dir.path if isinstance(od_or_dir, OutputDir) else Path(od_or_dir)
    if isinstance(od_or_dir, OutputDir) and "run.json" not in od_or_dir.listed():
        od_or_dir.claim("run.json")
    path = run_dir / "run.json"
    data = read_json_object(path)
    data.update(fields)
    if "training_distribution" in data:  # the long record last, after the run's facts
        data["training_distribution"] = data.pop("training_distribution")
    atomic_write_text(path, json.dumps(data, indent=2))
    return data


def new_format(run_dir: Path) -> bool:
    """The run was created, in this directory, by a train.py that writes checkpoint markers (see
    :mod:`.checkpoints`): then a checkpoint without its marker is the remains of an interrupted write."""
    manifest = read_manifest(Path(run_dir)) or {}
    return int(read_json_object(Path(run_dir) / "run.json").get("checkpoint_format", 0)) >= FORMAT and \
        manifest.get("tool") == TOOL and "adopted" not in manifest


def read_run(run_dir: Path) -> tuple[str, str, int, dict]:
    """(algo, env_id, seed, hyperparameters) of an existing run directory."""
    import yaml

    meta_path, conf_path = run_dir / "run.json", run_dir / "config.yml"
    if not meta_path.is_file() or not conf_path.is_file():
        raise CLIError(f"{run_dir} is not a run directory of train.py (needs run.json and config.yml)")
    try:
        meta = json.loads(meta_path.read_text())
        data = cfg.load_yaml(conf_path)  # size-checked, as a --config file
        algo, env_id, seed = meta["algo"], meta["env_id"], int(meta.get("seed", 0))
        hp = data[env_id]
    except (json.JSONDecodeError, yaml.YAMLError, KeyError, TypeError, ValueError) as e:
        raise CLIError(f"{run_dir}: unreadable run.json / config.yml ({type(e).__name__}: {e})") from None
    if algo not in cfg.ALGOS:
        raise CLIError(f"{meta_path}: unknown algorithm {algo!r}")
    try:
        hp = cfg.validate_hyperparams(algo, hp, str(conf_path))
    except ValueError as e:
        raise CLIError(str(e)) from None
    return algo, env_id, seed, hp


def find_checkpoint(path: str | Path) -> tuple[Path | None, Path]:
    """(checkpoint zip or None, run dir) for ``--resume PATH`` (a run directory or a zip); changes nothing.

    For a directory: the newest complete checkpoint; else its ``model.zip``; else None
    (a run that stopped before its first checkpoint, which resumes from step 0).
    """
    p = Path(path)
    if p.is_file():
        if p.suffix != ".zip":
            raise CLIError(f"--resume expects a run directory or a checkpoint .zip, got {p}")
        return p, run_dir_of(p)
    if not p.is_dir():
        raise CLIError(f"--resume: no such run directory or checkpoint: {p}")
    s = scan(p / "checkpoints", new_format(p))
    if s.complete:
        return s.complete[-1].model, p
    if (p / "model.zip").is_file():
        return p / "model.zip", p
    return None, p
