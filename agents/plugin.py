"""Registers the trained-model loader in :mod:`hyperloop_env.plugins` (entry point ``agents``)."""

from __future__ import annotations

from hyperloop_env import plugins

from .policy import load_policy


def _load(path, env_id, env_kwargs, **options):
    return load_policy(path, env_id=env_id, env_kwargs=env_kwargs, **options)


def register() -> None:
    plugins.register_model_loader(_load)


register()
