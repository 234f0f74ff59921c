"""A small registry that the layers above ``hyperloop_env`` fill: controllers and model loaders.

``hyperloop_env`` (physics, tasks, envs, evaluator) knows nothing of the packages
built on it. Whatever the benchmark CLI or the reproduction needs from above (a
classical controller by name, a trained model loaded from a file) it asks this
registry for, and the upper layers register themselves in it:

* ``register_controller(name, factory, observe=...)``: ``factory(env, **options)``
  returns an object with SB3's ``predict(obs, state, episode_start, deterministic)``;
  ``observe`` is the observation mode it needs (``"sensors"`` or ``"state"``), so a
  benchmark builds its env accordingly.
* ``register_model_loader(loader, suffixes=...)``: ``loader(path, env_id=..., env_kwargs=...)``
  returns such a policy for a saved model file; ``suffixes`` (e.g. ``(".onnx",)``) are the
  file suffixes it loads (None: any), so a ``.zip`` and an ``.onnx`` reach different loaders.
* ``register_clairvoyant(fn)``: ``fn(env_id, env_kwargs, scenario, seed)`` returns the
  clairvoyant (hindsight) controller's result on that episode as a dict (``applies``, ``reason``,
  ``wk_rms_m_s2``, …; ``baselines.clairvoyant.episode_clairvoyant``), so that the benchmark's
  ``--bound`` reports the headroom to it without importing ``baselines``.

The upper layers are found the way Gymnasium finds env plugins: through the
entry-point group ``hyperloop_env.plugins`` (declared in ``pyproject.toml``; each
entry names a module whose import registers its part). :func:`load_plugins` imports
them, once, the first time a name is asked for, so importing ``hyperloop_env`` or
any of its modules never loads ``baselines`` or ``agents``. Third-party packages can
add controllers the same way, or call :func:`register_controller` directly.
"""

from __future__ import annotations

import dataclasses
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

__all__ = [
    "ENTRY_POINT_GROUP",
    "ControllerEntry",
    "register_controller",
    "register_model_loader",
    "controller_names",
    "controller_entry",
    "make_controller",
    "load_model",
    "load_plugins",
    "register_clairvoyant",
    "clairvoyant_function",
]

#: entry-point group whose modules register controllers and model loaders on import
ENTRY_POINT_GROUP = "hyperloop_env.plugins"


@dataclasses.dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: its factory and the observation mode it needs."""

    name: str
    factory: Callable[..., Any]
    observe: str | None = None  # "sensors", "state", or None (works on what the env gives)
    description: str = ""
    env_overrides: tuple = ()  # (name, value) pairs of other env arguments it needs, e.g. (("preview_s", 0.5),)

    def env_kwargs_for(self, env_kwargs: dict | None = None) -> dict:
        """``env_kwargs`` with the observation mode and the other env arguments this controller needs."""
        kw = dict(env_kwargs or {})
        if self.observe is not None:
            kw["observe"] = self.observe
        kw.update(dict(self.env_overrides))
        return kw


_CONTROLLERS: dict[str, ControllerEntry] = {}
_MODEL_LOADERS: list[tuple[Callable[..., Any], tuple[str, ...] | None]] = []  # (loader, suffixes), newest first
_CLAIRVOYANT: list[Callable[..., dict]] = []  # the newest first
_loaded = False
_load_errors: list[str] = []


def register_controller(name: str, factory: Callable[..., Any], *, observe: str | None = None,
                        description: str = "", env_overrides: dict | None = None) -> None:
    """Register ``factory(env, **options)`` under ``name`` (a later registration replaces it).

    ``observe`` and ``env_overrides`` (other env arguments, e.g. ``{"preview_s": 0.5}``)
    declare what the controller needs of its env: the benchmark builds it accordingly
    and labels the row.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"controller name must be a non-empty string, got {name!r}")
    if observe not in (None, "sensors", "state"):
        raise ValueError(f"observe must be None, 'sensors' or 'state', got {observe!r}")
    if not callable(factory):
        raise TypeError(f"controller factory for {name!r} must be callable, got {factory!r}")
    _CONTROLLERS[name] = ControllerEntry(name, factory, observe, description,
                                         tuple(sorted(dict(env_overrides or {}).items())))


def register_model_loader(loader: Callable[..., Any], suffixes=None) -> None:
    """Register ``loader(path, env_id=..., env_kwargs=...)`` for saved models whose file suffix is one of
    ``suffixes`` (e.g. ``(".zip",)``, case-insensitive; None: any file). :func:`load_model` uses the newest
    loader that takes the path's suffix."""
    if not callable(loader):
        raise TypeError(f"model loader must be callable, got {loader!r}")
    if suffixes is not None:
        if isinstance(suffixes, str):
            suffixes = (suffixes,)
        suffixes = tuple(str(s).lower() for s in suffixes)
        if not suffixes or any(not s.startswith(".") for s in suffixes):
            raise ValueError(f"suffixes must be file suffixes like '.zip', got {suffixes!r}")
    _MODEL_LOADERS[:] = [e for e in _MODEL_LOADERS if e[0] is not loader]
    _MODEL_LOADERS.insert(0, (loader, suffixes))


def register_clairvoyant(fn: Callable[..., dict]) -> None:
    """Register ``fn(env_id, env_kwargs, scenario, seed) -> dict``: the clairvoyant controller of one episode (the
    newest registration is used). The dict has ``applies`` (bool), ``reason`` (why not, when it does not apply)
    and, where it applies, ``wk_rms_m_s2`` (the Wk its replay on the env reached) and what else it reports."""
    if not callable(fn):
        raise TypeError(f"clairvoyant function must be callable, got {fn!r}")
    _CLAIRVOYANT[:] = [f for f in _CLAIRVOYANT if f is not fn]
    _CLAIRVOYANT.insert(0, fn)


def clairvoyant_function() -> Callable[..., dict]:
    """The registered clairvoyant function (:func:`register_clairvoyant`); ValueError if none is registered."""
    load_plugins()
    if not _CLAIRVOYANT:
        raise ValueError(_missing("clairvoyant function"))
    return _CLAIRVOYANT[0]


def load_plugins() -> None:
    """Import every module of the ``hyperloop_env.plugins`` entry-point group (once)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            ep.load()
        except Exception as e:  # noqa: BLE001 - one broken plugin must not hide the others
            _load_errors.append(f"{ep.name} ({ep.value}): {type(e).__name__}: {e}")


def _missing(what: str) -> str:
    msg = (f"no {what} registered: the packages that provide them (baselines, agents) are found through the "
           f"'{ENTRY_POINT_GROUP}' entry points, which `pip install -e .` declares")
    if _load_errors:
        msg += "; loading them failed: " + "; ".join(_load_errors)
    return msg


def controller_names() -> tuple[str, ...]:
    """The registered controller names, in registration order."""
    load_plugins()
    return tuple(_CONTROLLERS)


def controller_entry(name: str) -> ControllerEntry:
    """The registry entry of ``name``; ValueError listing the known names if there is none."""
    load_plugins()
    if not _CONTROLLERS:
        raise ValueError(_missing("controllers"))
    if name not in _CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose from {', '.join(_CONTROLLERS)}")
    return _CONTROLLERS[name]


def make_controller(name: str, env, **options):
    """Build the registered controller ``name`` for ``env`` (options go to its factory)."""
    return controller_entry(name).factory(env, **options)


def load_model(path, env_id: str, env_kwargs: dict | None = None, **options):
    """A saved model as a policy, through the newest registered loader for its file suffix (options go to it)."""
    load_plugins()
    if not _MODEL_LOADERS:
        raise ValueError(_missing("model loaders"))
    suffix = Path(path).suffix.lower()
    for loader, suffixes in _MODEL_LOADERS:
        if suffixes is None or suffix in suffixes:
            return loader(path, env_id=env_id, env_kwargs=dict(env_kwargs or {}), **options)
    known = sorted({s for _, sfx in _MODEL_LOADERS for s in (sfx or ())})
    raise ValueError(f"no model loader takes {suffix or 'files without a suffix'!r} files ({path}); the registered "
                     f"loaders take {', '.join(known)}")
