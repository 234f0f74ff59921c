"""The tuning's configuration key (what the tuned ``lqr`` options depend on) and its cache of tuned options.

:func:`config_identity` reads what the tuned ``lqr`` options depend on from an env, :func:`config_key`
hashes it with :data:`TUNING_VERSION`, and :func:`lookup` finds an entry in the shipped or the user cache
(:func:`read_cache`, :func:`write_entry`: one cache file). :mod:`baselines.tuning` uses them and
re-exports the names of its own ``__all__``.

The cache file is ``{"format": 1, "entries": {...}}``. :func:`write_entry` never replaces a file it
did not write: a readable file of another format (a user's file that happens to carry the name) is
refused (:class:`CacheFileError`, naming it) unless ``overwrite``, which moves it aside first; an
unreadable file (truncated, not JSON) is moved aside under a new name, with a warning, and a new
cache started. Writes are atomic (a temporary file renamed into place).
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import os
import warnings
from pathlib import Path

import numpy as np

import hyperloop_env
from hyperloop_env.envs import tasks
from hyperloop_env.envs.config import EnvConfig

from ..base import find_core

__all__ = [
    "TUNING_VERSION",
    "EPISODE_S",
    "CACHE_DIR_ENV",
    "CACHE_FILE",
    "config_identity",
    "config_key",
    "env_arguments",
    "user_cache_path",
    "package_cache_path",
    "lookup",
    "SET_BY_TUNING",
    "find_config",
    "plain",
    "read_cache",
    "write_entry",
    "check_cache_file",
    "CacheFileError",
    "CACHE_FORMAT",
]

#: version of the procedure: part of the cache key (bump it when the procedure changes)
TUNING_VERSION = 1
#: the episode length of the objective (the speed profile in the key is sampled over it)
EPISODE_S = 5.0
#: environment variable naming the user cache directory
CACHE_DIR_ENV = "HYPERLOOP_ENV_CACHE_DIR"
CACHE_FILE = "lqr_tuned.json"
#: the ``"format"`` of the cache files this module writes
CACHE_FORMAT = 1
#: env arguments the tuning's rollouts set themselves
SET_BY_TUNING = ("observe", "scenario", "episode_s", "render_mode")


# ---------------------------------------------------------------------------
# The configuration and its key


def find_config(env, depth=0):
    """The EnvConfig and the env id behind a single env, a vector env or an SB3 VecEnv (or (None, None))."""
    if depth > 16 or env is None:
        return None, None
    spec = getattr(env, "spec", None)
    cfg = getattr(env, "config", None)
    if isinstance(cfg, EnvConfig):
        return cfg, getattr(spec, "id", None)
    try:
        u = env.unwrapped
    except Exception:  # noqa: BLE001 - some VecEnvs raise on unknown attributes
        u = None
    candidates = [u] if u is not None and u is not env else []
    candidates += [getattr(env, a, None) for a in ("venv", "env")]
    envs = getattr(env, "envs", None)
    if isinstance(envs, (list, tuple)) and envs:
        candidates.append(envs[0])
    for inner in candidates:
        if inner is None or inner is env:
            continue
        cfg, env_id = find_config(inner, depth + 1)
        if cfg is not None:
            return cfg, env_id or getattr(spec, "id", None)
    return None, None


def env_arguments(env) -> tuple[str, dict]:
    """``(env_id, env_kwargs)`` that rebuild ``env``'s configuration (for the tuning's own rollouts)."""
    cfg, env_id = find_config(env)
    if cfg is None:
        core = find_core(env)
        if core is None:
            raise ValueError(f"cannot find a hyperloop_env configuration in {type(env).__name__}")
        raise ValueError(f"cannot read the configuration of {type(env).__name__} (no EnvConfig): tune it with "
                         "tune_lqr(env_id, env_kwargs) or the CLI")
    if env_id is None:
        env_id = hyperloop_env.POD_ID if cfg.n_corners == 2 else hyperloop_env.QUARTER_ID
    kw = {name: getattr(cfg, name) for name in cfg.field_names() if name not in SET_BY_TUNING}
    return env_id, kw


def plain(x):
    """A JSON-able, canonical form of a configuration value."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in sorted(x.items())}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [plain(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    return x


def config_identity(env, env_id: str | None = None, sensor_delay_steps: int | None = None) -> dict:
    """What the tuned options depend on, read from the env's simulation core.

    The env id, the number of corners, the actuators (all ActuatorParams fields), the
    vehicle (pod) or corner (quarter) parameters, ``linear``, the control step and RK4
    substeps, the sensor delay (the full-state ``lqr``'s observation is delayed too;
    ``sensor_delay_steps`` overrides the env's), the speed (its profile sampled at 21
    points over the tuning's 5 s episode when there is one), the roughness level and
    form, the domain randomisation and the episode-end limits (travel, minimum and
    maximum gap, pitch).
    """
    core = find_core(env)
    if core is None:
        raise ValueError(f"cannot find a hyperloop_env simulation core in {type(env).__name__}")
    if env_id is None:
        _, env_id = find_config(env)
    if env_id is None:
        env_id = hyperloop_env.POD_ID if core.n_corners == 2 else hyperloop_env.QUARTER_ID
    if core._profile is None:
        profile = None
    else:
        profile = [round(core._profile(float(t))[0], 12) for t in np.linspace(0.0, EPISODE_S, 21)]
    t = core.task
    return plain({
        "env_id": env_id,
        "n_corners": core.n_corners,
        "actuators": core.actuators,
        "vehicle" if core.n_corners == 2 else "quarter": core.vehicle if core.n_corners == 2 else core.quarter,
        "linear": core.linear,
        "control_dt_s": core.control_dt_s,
        "substeps": core.substeps,
        "sensor_delay_steps": int(core.layout[tasks.L_D1]) - 1 if sensor_delay_steps is None
        else int(sensor_delay_steps),
        "speed_m_s": core.speed0,
        "speed_profile": profile,
        "roughness_A_m": core.roughness_A_m,
        "roughness_form": core.roughness_form,
        "domain_randomization": core.domain_randomization,
        "limits": {"travel_limit_m": t.travel_limit_m, "min_gap_m": t.min_gap_m, "max_gap_m": core.max_gap_m,
                   "max_pitch_rad": t.max_pitch_rad},
    })


def config_key(identity: dict) -> str:
    """A stable hash of (the configuration, the procedure's version): 16 hex digits."""
    text = json.dumps({"identity": identity, "procedure": TUNING_VERSION}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------
# The cache


def user_cache_path() -> Path:
    """The user cache: ``lqr_tuned.json`` in ``$HYPERLOOP_ENV_CACHE_DIR``, ``$XDG_CACHE_HOME/hyperloop_env`` or
    ``~/.cache/hyperloop_env``."""
    d = os.environ.get(CACHE_DIR_ENV)
    if not d:
        xdg = os.environ.get("XDG_CACHE_HOME")
        d = os.path.join(xdg, "hyperloop_env") if xdg else os.path.join(os.path.expanduser("~"), ".cache",
                                                                         "hyperloop_env")
    return Path(d) / CACHE_FILE


def package_cache_path() -> Path:
    """The entries the package ships (``baselines/data/lqr_tuned.json``)."""
    return Path(__file__).resolve().parents[1] / "data" / CACHE_FILE


class CacheFileError(ValueError):
    """A cache file this module did not write is in the way (never replaced without ``overwrite``)."""


def _load(path: Path):
    """``("missing", None)``, ``("ours", entries)``, ``("foreign", None)`` or ``("unreadable", reason)``."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        return "missing", None
    if path.is_dir():
        return "foreign", None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        return "unreadable", str(e)
    if isinstance(data, dict) and data.get("format") == CACHE_FORMAT and isinstance(data.get("entries"), dict):
        return "ours", data["entries"]
    return "foreign", None


def read_cache(path: Path) -> dict:
    """The entries of the cache file ``path`` ({} if it is missing, not a cache, or unreadable: with a warning)."""
    state, value = _load(path)
    if state == "ours":
        return value
    if state == "unreadable":
        warnings.warn(f"baselines.tuning: cannot read the cache {path} ({value}); not using it", stacklevel=3)
    elif state == "foreign":
        warnings.warn(f"baselines.tuning: {path} is not a tuning cache (no \"format\": {CACHE_FORMAT} header); "
                      "not using it", stacklevel=3)
    return {}


def _foreign_message(path: Path) -> str:
    return (f"{path} is not a cache file baselines.tuning wrote (no \"format\": {CACHE_FORMAT} header with "
            "\"entries\"): it is never replaced; move it away, choose another --cache-dir, or pass --overwrite "
            "to move it aside and start a new cache there")


def check_cache_file(path: Path, overwrite: bool = False) -> None:
    """Raise :class:`CacheFileError` if :func:`write_entry` would refuse ``path``; changes nothing.

    Also refuses a location that cannot be written (a parent that is a file, no permission).
    """
    path = Path(path)
    state, _ = _load(path)
    if state == "foreign" and (path.is_dir() or not overwrite):
        raise CacheFileError(_foreign_message(path) if not path.is_dir() else
                             f"cache file {path} is a directory: choose another --cache-dir")
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise CacheFileError(f"cannot create the cache directory {path.parent}: {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CacheFileError(f"cache location {parent} is not writable: choose another --cache-dir")


def _move_aside(path: Path, why: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%dT%H%M%S")
    aside = path.with_name(f"{path.name}.{why}-{stamp}")
    k = 1
    while aside.exists() or aside.is_symlink():
        k += 1
        aside = path.with_name(f"{path.name}.{why}-{stamp}-{k}")
    os.replace(path, aside)
    return aside


def write_entry(path: Path, key: str, entry: dict, overwrite: bool = False) -> None:
    """Add ``entry`` under ``key`` (read, update, write a temporary file, rename: never a half-written file).

    A file of another format is refused (:class:`CacheFileError`) unless ``overwrite``, which
    moves it aside first; an unreadable one is moved aside with a warning (its name said).
    Neither is ever deleted.
    """
    path = Path(path)
    check_cache_file(path, overwrite)
    path.parent.mkdir(parents=True, exist_ok=True)
    state, value = _load(path)
    entries = value if state == "ours" else {}
    if state == "unreadable":
        aside = _move_aside(path, "unreadable")
        warnings.warn(f"baselines.tuning: the cache {path} could not be read ({value}); moved it aside to "
                      f"{aside.name} and started a new cache", stacklevel=2)
    elif state == "foreign":  # only with overwrite (check_cache_file refused it otherwise)
        aside = _move_aside(path, "not-a-cache")
        warnings.warn(f"baselines.tuning: {path} was not a tuning cache; --overwrite: moved it aside to "
                      f"{aside.name} and started a new cache", stacklevel=2)
    entries = dict(entries)
    entries[key] = entry
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"format": CACHE_FORMAT, "entries": dict(sorted(entries.items()))}, indent=1,
                              sort_keys=True) + "\n")
    os.replace(tmp, path)


def lookup(key: str, cache_dir: str | os.PathLike | None = None) -> dict | None:
    """The cache entry of ``key``: the package's, else the user cache's (or ``cache_dir``'s); None if neither."""
    entry = read_cache(package_cache_path()).get(key)
    if entry is not None:
        return dict(entry, source="package")
    path = Path(cache_dir) / CACHE_FILE if cache_dir is not None else user_cache_path()
    entry = read_cache(path).get(key)
    return dict(entry, source=str(path)) if entry is not None else None
