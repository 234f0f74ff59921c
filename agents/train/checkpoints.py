"""Checkpoints that are whole or absent, and a resume that continues exactly.

A checkpoint at ``N`` env steps is a set of files in ``checkpoints/`` (names as SB3's
CheckpointCallback, plus the trainer state)::

    rl_model_<N>_steps.zip                 the model (policy, optimisers, step count, last observation)
    rl_model_replay_buffer_<N>_steps.pkl   SAC/TD3: the replay buffer (the newest checkpoint's only)
    rl_model_vecnormalize_<N>_steps.pkl    the VecNormalize statistics (when normalize)
    rl_model_trainer_<N>_steps.pkl         the trainer state: the training envs mid-episode, the random
                                           generators (torch, numpy, python, the action space), the
                                           action noise and VecNormalize's running returns
    rl_model_<N>_steps.complete            written last: the files above and their sizes

Each file is written under a temporary name (``.<name>.tmp-<pid>``) and renamed into place
once all are written; the ``.complete`` marker comes after the renames, then ``state.json``.
A kill at any moment therefore leaves either a complete set or files without a marker
and temporaries, which :func:`clean_up` (run under the run directory's lock, at the next
start) removes, saying what it removed. :func:`scan` lists the complete checkpoints;
``--resume`` takes the newest one.

Checkpoints are taken between two iterations of SB3's loop (at the start of a rollout, after
the previous update) or at the end of ``learn``, where the model, the replay buffer and the
envs agree. Restored from there (:func:`restore_trainer_state`), a resumed run continues
bit for bit as an uninterrupted one would. A checkpoint that lacks a part (written before
the trainer state existed, or an older one whose replay buffer was pruned) still resumes,
and :attr:`Checkpoint.lost` says what is lost.
"""

from __future__ import annotations

import dataclasses
import datetime
import inspect
import io
import json
import os
import pickle
import random
import re
from pathlib import Path

from .common import CHECKPOINT_PREFIX, warn

STATE_JSON = "state.json"
MARKER_SUFFIX = ".complete"
FORMAT = 2

#: rl_model_<N>_steps.zip, rl_model_<kind>_<N>_steps.pkl, rl_model_<N>_steps.complete
_FILE = re.compile(rf"^{CHECKPOINT_PREFIX}_(?:(?P<kind>replay_buffer|vecnormalize|trainer)_)?(?P<steps>\d+)_steps"
                   rf"(?P<ext>\.zip|\.pkl|{re.escape(MARKER_SUFFIX)})$")
#: what a write in progress leaves: ours (.<name>.tmp-<pid>) and the earlier _atomic_save's (.<name>.tmp.<ext>)
_TEMP = re.compile(r"^\.(?P<name>.+)\.tmp(?:-\d+|\.[A-Za-z0-9]+)$")


def names(n: int) -> dict:
    """The file names of the checkpoint at ``n`` steps, by part."""
    p = CHECKPOINT_PREFIX
    return {"model": f"{p}_{n}_steps.zip", "replay_buffer": f"{p}_replay_buffer_{n}_steps.pkl",
            "vecnormalize": f"{p}_vecnormalize_{n}_steps.pkl", "trainer": f"{p}_trainer_{n}_steps.pkl",
            "marker": f"{p}_{n}_steps{MARKER_SUFFIX}"}


def steps_of(path: Path) -> int:
    """N of a checkpoint file name (-1 if it is not one)."""
    m = _FILE.match(Path(path).name)
    return int(m["steps"]) if m else -1


def temp_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def atomic_write(path: Path, write) -> None:
    """``write(tmp)`` then rename onto ``path``: a file that exists is complete."""
    tmp = temp_path(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda p: p.write_text(text))


# --------------------------------------------------------------------------- trainer state


def _rebuild_vec_wrapper(cls, state):
    obj = cls.__new__(cls)
    obj.__dict__.update(state)
    obj.class_attributes = dict(inspect.getmembers(cls))  # what VecEnvWrapper.__init__ sets
    return obj


def _module_attribute(module: str, name: str):
    import importlib

    return getattr(importlib.import_module(module), name)


def _where_defined(dispatcher) -> tuple[str, str] | None:
    """(module, name) under which a compiled kernel is a module attribute, or None."""
    import sys

    module = getattr(getattr(dispatcher, "py_func", None), "__module__", None)
    for name, value in vars(sys.modules.get(module) or object()).items():
        if value is dispatcher:
            return module, name
    return None


def _dump_envs(venv) -> bytes:
    """The training VecEnv (below VecNormalize) pickled.

    SB3's wrappers keep a dict of their class's members, which does not pickle: it is
    rebuilt on load instead. The env's compiled kernels are pickled by reference (a numba
    dispatcher pickled by value loses numba's on-disk cache and recompiles: 20 s).
    """
    import cloudpickle
    from numba.core.dispatcher import Dispatcher
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class Pickler(cloudpickle.Pickler):
        def reducer_override(self, obj):
            if isinstance(obj, VecEnvWrapper):
                return _rebuild_vec_wrapper, (type(obj), {k: v for k, v in obj.__dict__.items()
                                                          if k != "class_attributes"})
            if isinstance(obj, Dispatcher):
                where = _where_defined(obj)
                if where is not None:
                    return _module_attribute, where
            return super().reducer_override(obj)

    buf = io.BytesIO()
    Pickler(buf).dump(venv)
    return buf.getvalue()


def trainer_state(model) -> dict | None:
    """What SB3 does not save but an exact continuation needs (None if the envs cannot be pickled)."""
    import numpy as np
    import torch

    env = model.get_env()
    vn = model.get_vec_normalize_env()
    inner = env if vn is None else (vn.venv if vn is env else None)
    if inner is None:
        return None
    try:
        envs = _dump_envs(inner)
    except Exception as e:  # noqa: BLE001 - an env that does not pickle: the checkpoint resumes, not exactly
        warn(f"the training envs cannot be saved ({type(e).__name__}: {e}); a resumed run will restart them")
        return None
    state = {"format": 1, "envs": envs, "vecnormalize_returns": None if vn is None else np.array(vn.returns),
             "torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate(),
             "action_space": model.action_space.np_random.bit_generator.state,
             "action_noise": getattr(model, "action_noise", None)}
    if torch.cuda.is_available() and model.device.type == "cuda":
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def load_trainer_state(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            state = pickle.load(f)
        if not isinstance(state, dict) or state.get("format") != 1:
            raise ValueError("not a trainer state of this train.py")
        return state
    except Exception as e:  # noqa: BLE001 - pickle, EOF and attribute errors all mean "unusable"
        raise ValueError(f"cannot read {path}: {type(e).__name__}: {e}") from None


def restore_envs(state: dict, vecnormalize_path: Path | None, normalize: dict | None = None):
    """The training VecEnv as it was at the checkpoint, with VecNormalize on top: loaded from
    ``vecnormalize_path``, or new with the arguments ``normalize`` when that is None."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = pickle.loads(state["envs"])
    if vecnormalize_path is None and normalize is not None:
        return VecNormalize(venv, **normalize)
    if vecnormalize_path is not None:
        venv = VecNormalize.load(str(vecnormalize_path), venv)
        venv.training = True
        if state.get("vecnormalize_returns") is not None:
            venv.returns = state["vecnormalize_returns"]  # VecNormalize.save leaves them out
    return venv


def restore_random_state(model, state: dict) -> None:
    """The random generators as they were at the checkpoint (after loading, which reseeds them)."""
    import numpy as np
    import torch

    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


# --------------------------------------------------------------------------- saving


def save_checkpoint(model, ckpt_dir: Path, od=None, interrupted: bool = False, keep_replay_buffers: int = 1,
                    with_trainer_state: bool = True) -> Path:
    """The checkpoint at ``model.num_timesteps`` (see the module docstring); returns the model zip.

    ``od``: the run's :class:`~hyperloop_env.utils.outdir.OutputDir`, where the files are recorded.
    Older replay buffers are deleted after the new set is complete, keeping ``keep_replay_buffers``.
    """
    ckpt_dir = Path(ckpt_dir)
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    n = int(model.num_timesteps)
    nm = names(n)
    parts = [("model", lambda p: model.save(p))]
    if getattr(model, "replay_buffer", None) is not None:
        parts.append(("replay_buffer", lambda p: model.save_replay_buffer(p)))
    vn = model.get_vec_normalize_env()
    if vn is not None:
        parts.append(("vecnormalize", lambda p: vn.save(str(p))))
    state = trainer_state(model) if with_trainer_state else None
    if state is not None:
        def dump(p, state=state):
            with open(p, "wb") as f:
                pickle.dump(state, f)

        parts.append(("trainer", dump))
    if od is not None:
        rel = ckpt_dir.relative_to(od.path)
        for f in [nm[k] for k, _ in parts] + [nm["marker"], STATE_JSON]:
            od.claim(str(rel / f))
    temps = []
    try:
        for kind, write in parts:
            tmp = temp_path(ckpt_dir / nm[kind])
            temps.append(tmp)
            write(tmp)
        (ckpt_dir / nm["marker"]).unlink(missing_ok=True)  # rewriting N: incomplete until its new marker
        for (kind, _), tmp in zip(parts, temps):
            os.replace(tmp, ckpt_dir / nm[kind])
    finally:
        for tmp in temps:
            if tmp.exists():
                tmp.unlink()
    files = {k: (nm[k] if any(k == kind for kind, _ in parts) else None)
             for k in ("model", "replay_buffer", "vecnormalize", "trainer")}
    now = datetime.datetime.now().isoformat(timespec="seconds")
    marker = {"format": FORMAT, "num_timesteps": n, "files": files, "interrupted": bool(interrupted), "time": now,
              "sizes": {f: (ckpt_dir / f).stat().st_size for f in files.values() if f}}
    atomic_write_text(ckpt_dir / nm["marker"], json.dumps(marker, indent=2))
    atomic_write_text(ckpt_dir / STATE_JSON, json.dumps(
        {"num_timesteps": n, "checkpoint": nm["model"], "replay_buffer": files["replay_buffer"],
         "vecnormalize": files["vecnormalize"], "trainer": files["trainer"], "interrupted": bool(interrupted),
         "time": now}, indent=2))
    buffers = sorted((p for p in ckpt_dir.glob(f"{CHECKPOINT_PREFIX}_replay_buffer_*_steps.pkl")
                      if _FILE.match(p.name)), key=steps_of)
    for old in buffers[:-keep_replay_buffers] if keep_replay_buffers > 0 else buffers:
        if old.name != files["replay_buffer"]:
            old.unlink(missing_ok=True)
    return ckpt_dir / nm["model"]


# --------------------------------------------------------------------------- finding


@dataclasses.dataclass
class Checkpoint:
    """A checkpoint that can be resumed from; ``None`` parts are missing (see :attr:`lost`)."""

    steps: int
    model: Path
    vecnormalize: Path | None
    replay_buffer: Path | None
    trainer: Path | None
    interrupted: bool = False
    marked: bool = True  # False: written before the .complete markers (no guarantee the set is whole)

    @property
    def label(self) -> str:
        return f"checkpoint {self.steps}" if self.steps >= 0 else str(self.model.name)

    def lost(self, off_policy: bool, normalize: bool) -> list[str]:
        """What a resume from here lacks, as sentences."""
        out = []
        if normalize and self.vecnormalize is None:
            out.append(f"{self.label} has no VecNormalize statistics: normalisation starts afresh")
        if off_policy and self.replay_buffer is None:
            out.append(f"{self.label} has no replay buffer (only the newest checkpoint keeps one): "
                       "continuing with an empty buffer")
        if self.trainer is None:
            out.append(f"{self.label} has no trainer state (written by an earlier train.py, or its envs could "
                       "not be saved): the training envs restart on new seeds and the random generators are "
                       "reseeded, so the run will not match an uninterrupted one")
        return out


@dataclasses.dataclass
class Scan:
    complete: list  # Checkpoint, oldest first
    partial: dict  # steps -> [Path]: files of a checkpoint whose write did not finish
    temps: list  # Path: temporaries of an interrupted write
    damaged: dict  # steps -> reason: a marker whose files are not all there (not removed)


def _intact(path: Path, size) -> bool:
    try:
        return path.is_file() and (size is None or path.stat().st_size == int(size))
    except OSError:
        return False


def scan(ckpt_dir: Path, new_format: bool = True) -> Scan:
    """The checkpoints of ``ckpt_dir``.

    ``new_format``: the run was created by a train.py that writes markers, so files of a
    step without a marker are the remains of an interrupted write. In a run that started
    before markers existed, unmarked checkpoints count as complete (``marked=False``) and
    only those newer than its newest marked one are remains.
    """
    ckpt_dir = Path(ckpt_dir)
    result = Scan([], {}, [], {})
    if not ckpt_dir.is_dir():
        return result
    by_step: dict[int, dict] = {}
    for p in ckpt_dir.iterdir():
        if _TEMP.match(p.name) and p.is_file():
            result.temps.append(p)
            continue
        m = _FILE.match(p.name)
        if m and p.is_file():
            kind = m["kind"] or ("marker" if m["ext"] == MARKER_SUFFIX else "model")
            by_step.setdefault(int(m["steps"]), {})[kind] = p
    marked = {}
    for n, parts in by_step.items():
        if "marker" not in parts:
            continue
        try:
            info = json.loads(parts["marker"].read_text())
            files, sizes = info["files"], info.get("sizes", {})
        except (OSError, ValueError, KeyError, TypeError):
            result.damaged[n] = f"its marker {parts['marker'].name} is unreadable"
            continue
        missing = [files[k] for k in ("model", "vecnormalize", "trainer")
                   if files.get(k) and not _intact(ckpt_dir / files[k], sizes.get(files[k]))]
        if missing:
            result.damaged[n] = f"{', '.join(missing)} missing or changed"
            continue
        rb = files.get("replay_buffer")
        marked[n] = Checkpoint(
            n, ckpt_dir / files["model"],
            ckpt_dir / files["vecnormalize"] if files.get("vecnormalize") else None,
            ckpt_dir / rb if rb and _intact(ckpt_dir / rb, sizes.get(rb)) else None,
            ckpt_dir / files["trainer"] if files.get("trainer") else None,
            bool(info.get("interrupted")))
    newest_marked = max(marked, default=None)
    if new_format:
        threshold = -1 if newest_marked is None else newest_marked
    else:
        threshold = newest_marked if newest_marked is not None else None
    legacy = {}
    for n, parts in by_step.items():
        if n in marked or n in result.damaged:
            continue
        if threshold is not None and n > threshold:
            result.partial[n] = sorted(parts.values())
        elif "model" in parts:
            legacy[n] = Checkpoint(n, parts["model"], parts.get("vecnormalize"), parts.get("replay_buffer"), None,
                                   marked=False)
    if legacy and newest_marked is None:
        # before markers, state.json (written last) named the newest complete checkpoint; a newer zip may lack
        # its companions (an interrupted write): it stays on disk but is not resumed from
        try:
            named = steps_of(Path(json.loads((ckpt_dir / STATE_JSON).read_text())["checkpoint"]))
            legacy = {n: c for n, c in legacy.items() if n <= named}
        except (OSError, ValueError, KeyError, TypeError):
            pass
    result.complete = sorted([*marked.values(), *legacy.values()], key=lambda c: c.steps)
    return result


def clean_up(s: Scan, run_dir: Path, listed: set[str]) -> list[str]:
    """Remove what interrupted writes left; returns what was removed.

    Temporaries (ours by their name) and the files of checkpoints without a marker, if
    the manifest lists them (``listed``: they were claimed before they were written).
    Temporaries of the run directory's own files (model.zip, run.json, ...) too. Call it
    only while holding the run directory's lock (no write of ours is in progress then).
    """
    removed = []
    run_dir = Path(run_dir)
    victims = list(s.temps) + [p for ps in s.partial.values() for p in ps
                               if str(p.relative_to(run_dir)) in listed]
    for p in Path(run_dir).iterdir():
        m = _TEMP.match(p.name)
        if m and p.is_file() and m["name"] in _RUN_FILES:
            victims.append(p)
    for p in victims:
        try:
            size = p.stat().st_size
            p.unlink()
        except OSError:
            continue
        removed.append(f"{p.relative_to(run_dir)} ({size / 1e6:.1f} MB)" if size >= 100_000 else
                       str(p.relative_to(run_dir)))
    return removed


#: the run directory's own files (their temporaries are ours to remove)
_RUN_FILES = ("model.zip", "vecnormalize.pkl", "run.json", "config.yml", "evaluations.csv", STATE_JSON)


def checkpoint_of_zip(s: Scan, zip_path: Path) -> Checkpoint | None:
    """The complete checkpoint whose model is ``zip_path`` (None if that one is not complete)."""
    for c in s.complete:
        if c.model.resolve() == Path(zip_path).resolve():
            return c
    return None
