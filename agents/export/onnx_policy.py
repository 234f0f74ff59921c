"""An exported controller (``.onnx``) run by onnxruntime behind SB3's ``predict`` protocol.

:class:`OnnxPolicy` keeps one ``state`` row per env (zeros at ``episode_start``, all of them when
the batch size changes, as the baselines controllers do), so the shared evaluator runs it on the
raw env like any controller. It carries the env the graph was exported for (``observe``,
``env_overrides`` from the graph's metadata) and ``out_of_distribution(env_id, env_kwargs)``:
the model's training distribution (when the graph records one) plus, for a graph with a classical
part (a residual's base, a baseline), every env argument that differs from the condition its
design was exported for (the zip rebuilds its base for each condition; the graph cannot).
:func:`load_onnx_policy` is the model loader registered for ``.onnx`` files (:mod:`agents.plugin`).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np

from .. import distribution as dist
from .build import FORMAT_VERSION, design_config
from .deps import require_onnxruntime

__all__ = ["OnnxPolicy", "load_onnx_policy", "session_options", "read_metadata"]


def session_options(threads: int = 1):
    """onnxruntime SessionOptions with ``threads`` intra- and inter-op threads (1: one CPU thread)."""
    ort = require_onnxruntime()
    so = ort.SessionOptions()
    so.intra_op_num_threads = int(threads)
    so.inter_op_num_threads = int(threads)
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return so


def read_metadata(path) -> dict:
    """The ``metadata_props`` of an exported graph (ValueError if it is not one of this project's)."""
    ort = require_onnxruntime()
    try:
        sess = ort.InferenceSession(str(path), session_options(1), providers=["CPUExecutionProvider"])
    except Exception as e:  # noqa: BLE001 - onnxruntime raises its own exception types for a bad file
        raise ValueError(f"{path}: not a readable ONNX model ({type(e).__name__}: {e})") from None
    return _metadata(sess, path)


def _metadata(sess, path) -> dict:
    meta = dict(sess.get_modelmeta().custom_metadata_map)
    if meta.get("format") != FORMAT_VERSION or "n_state" not in meta:
        raise ValueError(f"{path}: not a controller exported by python -m agents.export (format "
                         f"{meta.get('format')!r}, expected {FORMAT_VERSION!r})")
    return meta


class OnnxPolicy:
    """A ``.onnx`` controller of :mod:`agents.export` as a policy (``predict``, batched, stateful).

    Parameters
    ----------
    path : str, Path or bytes
        The exported graph (a file, or its serialised bytes).
    threads : int
        onnxruntime intra-/inter-op threads (default 1: these graphs are tiny, more threads only cost).
    """

    def __init__(self, path, threads: int = 1):
        ort = require_onnxruntime()
        if isinstance(path, (bytes, bytearray)):  # a serialised graph (export and parity checks in memory)
            src, p = bytes(path), "<in-memory graph>"
        else:
            p = Path(path)
            if not p.is_file():
                raise FileNotFoundError(f"model file not found: {p}")
            src = str(p)
        try:
            self.session = ort.InferenceSession(src, session_options(threads), providers=["CPUExecutionProvider"])
        except Exception as e:  # noqa: BLE001
            raise ValueError(f"{p}: not a readable ONNX model ({type(e).__name__}: {e})") from None
        self.metadata = _metadata(self.session, p)
        m = self.metadata
        self.model_path = str(p)
        self.n_obs, self.n_act, self.n_state = int(m["n_obs"]), int(m["n_act"]), int(m["n_state"])
        self.control_dt_s = float(m["control_dt_s"])
        self.env_id = m["env_id"]
        self.observe = m["observe"]
        self.env_overrides = json.loads(m.get("env_overrides", "{}"))
        self.export_env_kwargs = json.loads(m.get("env_kwargs", "{}"))
        self.model_env_kwargs = json.loads(m.get("model_env_kwargs", "{}"))
        self.condition_dependent = json.loads(m.get("condition_dependent", "true"))
        self.design = json.loads(m["design_config"])
        td = m.get("training_distribution")
        self.training_distribution = json.loads(td) if td else None
        self._state: np.ndarray | None = None

    # -- SB3 protocol ------------------------------------------------------
    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """Actions for one observation ``(n_obs,)`` or a batch ``(N, n_obs)``; the graph's state is kept per env.

        ``episode_start`` (bool or (N,) bools) zeroes the rows of the envs that start an episode. The
        graph is the deterministic controller: ``deterministic=False`` is refused.
        """
        if not deterministic:
            raise ValueError(f"{self.model_path}: an exported controller is deterministic (its network's "
                             "deterministic action); deterministic=False cannot be honoured")
        obs = np.asarray(observation, dtype=np.float32)
        single = obs.ndim == 1
        if single:
            obs = obs[None]
        if obs.ndim != 2 or obs.shape[1] != self.n_obs:
            raise ValueError(f"{self.model_path}: observation must have shape ({self.n_obs},) or (N, {self.n_obs}), "
                             f"got {np.shape(observation)}")
        n = obs.shape[0]
        if self._state is None or self._state.shape[0] != n:
            self._state = np.zeros((n, self.n_state), dtype=np.float32)
        elif episode_start is not None:
            starts = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,))
            self._state[starts] = 0.0
        action, self._state = self.session.run(None, {"obs": obs, "state": self._state})
        return (action[0] if single else action), state

    def reset(self):
        """Forget every env's state (the next call starts new episodes)."""
        self._state = None

    # -- where it fits -----------------------------------------------------
    def design_mismatch(self, env_id: str, env_kwargs: dict | None = None) -> list[str]:
        """The env arguments in which ``env_id`` / ``env_kwargs`` differ from the condition the graph's classical
        part was designed for ([] for a graph without one, or when they agree)."""
        if not self.condition_dependent:
            return []
        kw = {**self.model_env_kwargs, **dict(env_kwargs or {})}
        kw["observe"] = self.observe
        kw.update(self.env_overrides)
        try:
            now = design_config(env_id, kw)
        except ValueError as e:
            return [f"env arguments not understood ({e})"]
        out = []
        for k in sorted(set(now) | set(self.design)):
            if now.get(k) != self.design.get(k):
                out.append(f"{k}={json.dumps(now.get(k))} (exported for {json.dumps(self.design.get(k))}; the "
                           "graph's classical part is not redesigned)")
        return out

    def out_of_distribution(self, env_id: str, env_kwargs: dict | None = None) -> list[str]:
        """The training distribution's reasons (as :meth:`agents.policy.TrainedPolicy.out_of_distribution`)
        plus :meth:`design_mismatch`."""
        reasons = []
        if self.training_distribution is not None:
            kw = dict(env_kwargs or {})
            kw["observe"] = self.observe
            kw.update(self.env_overrides)
            reasons += dist.out_of_distribution(self.training_distribution, env_id, kw)
        return reasons + self.design_mismatch(env_id, env_kwargs)

    def __repr__(self) -> str:
        return f"OnnxPolicy({self.model_path!r}, n_state={self.n_state}, observe={self.observe!r})"


def load_onnx_policy(path, env_id: str | None = None, env_kwargs: dict | None = None, threads: int = 1,
                     without_normalization: bool = False) -> OnnxPolicy:
    """An exported ``.onnx`` controller as a policy for ``env_id`` / ``env_kwargs``.

    ``without_normalization`` is accepted for the benchmark's sake and means nothing here (the
    normalisation is in the graph). Refuses (ValueError) an env id other than the graph's, or an env whose
    observation is not the graph's ``n_obs``; warns (``UserWarning``) when the env lies outside the
    model's training distribution or differs from the condition its classical part was designed for.
    """
    del without_normalization
    policy = OnnxPolicy(path, threads=threads)
    env_id = env_id or policy.env_id
    canon = dist.RETIRED_IDS.get(env_id, env_id)
    if canon != policy.env_id:
        raise ValueError(f"{path}: exported for {policy.env_id}, asked for {env_id}")
    kw = dict(env_kwargs or {})
    kw["observe"] = policy.observe
    kw.update(policy.env_overrides)
    probe = gym.make(policy.env_id, **kw)
    try:
        n_obs = int(probe.observation_space.shape[0])
        n_act = int(np.prod(probe.action_space.shape))
    finally:
        probe.close()
    if (n_obs, n_act) != (policy.n_obs, policy.n_act):
        raise ValueError(f"{path}: the graph takes {policy.n_obs} observations and gives {policy.n_act} actions; "
                         f"{policy.env_id} with {kw} has {n_obs} and {n_act}")
    reasons = policy.out_of_distribution(policy.env_id, env_kwargs)
    if reasons:
        warnings.warn(f"{path} is evaluated outside what it was exported for: " + "; ".join(reasons),
                      UserWarning, stacklevel=2)
    return policy
