"""Registers the classical controllers in :mod:`hyperloop_env.plugins` (entry point ``baselines``).

Imported through the ``hyperloop_env.plugins`` entry-point group when the benchmark
or the reproduction first asks for a controller by name.

``lqr`` and ``lqg`` are the tuned ones (:mod:`baselines.tuning`: the options cached for
the env's configuration, tuned once if there is no entry); their factories take
``tuned=False`` for the defaults, and ``lqr_default`` is the default ``lqr``. Options
given to a factory override the tuned ones.
"""

from __future__ import annotations

from hyperloop_env import plugins

from . import clairvoyant, mpc, preview_control
from .controllers import CONTROLLERS, make_controller
from .tuning import make_tuned_controller

#: the observation each controller needs; the others work on the env's sensors
OBSERVE = {"lqr": "state", "lqr_default": "state", "lqg": "sensors"}
#: controllers whose benchmark version is tuned to the env's configuration
TUNED = ("lqr", "lqg")


def _factory(name):
    if name in TUNED:
        def factory(env, tuned=True, **options):
            return make_tuned_controller(name, env, **options) if tuned else make_controller(name, env, **options)
    else:
        def factory(env, **options):
            return make_controller(name, env, **options)

    factory.__name__ = f"make_{name}"
    return factory


def _default_lqr(env, **options):
    return make_controller("lqr", env, **options)


def register() -> None:
    for name, cls in CONTROLLERS.items():
        doc = (cls.__doc__ or "").strip().splitlines()
        desc = doc[0] if doc else ""
        if name in TUNED:
            desc = f"{desc} (options tuned to the env's configuration, baselines.tuning)"
        plugins.register_controller(name, _factory(name), observe=OBSERVE.get(name), description=desc)
        if name == "lqr":
            plugins.register_controller("lqr_default", _default_lqr, observe="state",
                                        description=f"{doc[0] if doc else ''} (the default options, untuned)")
    # the preview references: exact state plus 0.5 s of guideway preview (baselines.preview_control, baselines.mpc)
    preview_control.register()
    mpc.register()
    # the clairvoyant controller of an episode, for the benchmark's --bound (baselines.clairvoyant)
    clairvoyant.register()


register()
