"""ONNX export of controllers (``python -m agents.export``): one graph per controller, its parity and latency.

* :mod:`agents.export.build`: :func:`export_model` (a trained model zip, its normalisation, history,
  network and residual base) and :func:`export_controller` (a registered classical controller) as
  one ONNX graph ``(obs, state) -> (action, next_state)``.
* :mod:`agents.export.onnx_policy`: :class:`OnnxPolicy`, the graph behind SB3's ``predict`` (the
  model loader for ``.onnx`` files that :mod:`agents.plugin` registers).
* :mod:`agents.export.latency`: one control step's p50 / p99 / max on one CPU thread.

onnx and onnxruntime are the optional extra ``export`` (``pip install hyperloop_env[export]``),
imported on first use. See docs/export.md.
"""

from .build import FORMAT_VERSION, NotExportable, export_controller, export_model, export_policy
from .deps import INSTALL_HINT, require_onnx, require_onnxruntime
from .onnx_policy import OnnxPolicy, load_onnx_policy, read_metadata, session_options

__all__ = ["FORMAT_VERSION", "NotExportable", "export_controller", "export_model", "export_policy", "INSTALL_HINT",
           "require_onnx", "require_onnxruntime", "OnnxPolicy", "load_onnx_policy", "read_metadata",
           "session_options"]
