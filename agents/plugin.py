"""Registers the model loaders in :mod:`hyperloop_env.plugins` (entry point ``agents``): SB3 zips and exported ONNX.

``.zip``: :func:`agents.policy.load_policy` (the model with its saved normalisation and residual
base). ``.onnx``: :func:`agents.export.load_onnx_policy` (a controller exported by
``python -m agents.export``; needs the ``export`` extra, imported only when such a file is loaded).
"""

from __future__ import annotations

from hyperloop_env import plugins

from .policy import load_policy


def _load(path, env_id, env_kwargs, **options):
    return load_policy(path, env_id=env_id, env_kwargs=env_kwargs, **options)


def _load_onnx(path, env_id, env_kwargs, **options):
    from .export.onnx_policy import load_onnx_policy

    return load_onnx_policy(path, env_id=env_id, env_kwargs=env_kwargs, **options)


def register() -> None:
    plugins.register_model_loader(_load, suffixes=(".zip",))
    plugins.register_model_loader(_load_onnx, suffixes=(".onnx",))


register()
