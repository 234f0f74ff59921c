"""The optional ``export`` extra: onnx and onnxruntime, imported on first use with a clear error."""

from __future__ import annotations

import importlib

__all__ = ["require_onnx", "require_onnxruntime", "INSTALL_HINT"]

INSTALL_HINT = "pip install hyperloop_env[export]"


def _require(module: str):
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"ONNX export needs the {module!r} package, which is not installed ({e}); install the "
                          f"optional extra: {INSTALL_HINT}") from None


def require_onnx():
    """The ``onnx`` module (ImportError naming the extra if it is missing)."""
    return _require("onnx")


def require_onnxruntime():
    """The ``onnxruntime`` module (ImportError naming the extra if it is missing)."""
    return _require("onnxruntime")
