"""ONNX graph building blocks of an exported controller: a small builder and one emitter per part.

Built by hand with ``onnx.helper`` rather than traced with ``torch.onnx.export``: torch 2.13's
default exporter (``dynamo=True``) needs ``onnxscript``, which is not installed here (no
network), and its TorchScript exporter is deprecated; more to the point, most of an
exported controller is not a torch module at all (the classical filters run in float64 in
numpy), and by hand each emitter mirrors the numpy code it replaces operation for
operation, in float64 where the controller computes in float64. The opset is 17
(onnxruntime 1.18+).

Conventions: every emitter takes the builder and tensor names and returns tensor names;
``obs64`` is the observation as float64 ``[batch, n_obs]``; ``first`` a bool ``[batch, 1]``
that is true on an episode's first observation; controller states are float64
``[batch, n]``. The corners of a pod are handled at once by block-diagonal matrices
(corner-major, as the controllers' ``reshape(N, n_act)`` lays out the action).
"""

from __future__ import annotations

import numpy as np

from .deps import require_onnx

__all__ = ["OPSET", "GraphBuilder", "corner_matrix", "corner_selector", "emit_realisation", "emit_lqg",
           "emit_preview", "emit_normalizer", "emit_mlp", "emit_frame_stack", "encode_state", "decode_state",
           "STATE_PRECISIONS"]

OPSET = 17
#: how the float64 controller state is kept in the float32 ``state`` tensor: ``"float32"`` (rounded each
#: step) or ``"split"`` (two float32 per value, hi + lo: about 48 bits, the filters' float64 recursion kept)
STATE_PRECISIONS = ("split", "float32")


class GraphBuilder:
    """Nodes and initializers of one ONNX graph; :meth:`op` adds a node and returns its output's name."""

    def __init__(self):
        self.onnx = require_onnx()
        self.nodes = []
        self.initializers = []
        self._count = 0

    def _name(self, prefix: str) -> str:
        self._count += 1
        return f"{prefix}_{self._count}"

    def const(self, value, dtype=np.float64, name: str = "c") -> str:
        """An initializer holding ``value`` (cast to ``dtype``)."""
        arr = np.asarray(value, dtype=dtype)
        n = self._name(name)
        self.initializers.append(self.onnx.numpy_helper.from_array(arr, n))
        return n

    def op(self, op_type: str, *inputs: str, name: str | None = None, **attrs) -> str:
        out = name or self._name(op_type.lower())
        self.nodes.append(self.onnx.helper.make_node(op_type, list(inputs), [out], **attrs))
        return out

    # -- shorthands --------------------------------------------------------
    def matmul(self, x: str, matrix: np.ndarray) -> str:
        return self.op("MatMul", x, self.const(matrix))

    def cast(self, x: str, to) -> str:
        tp = self.onnx.TensorProto
        return self.op("Cast", x, to={np.float32: tp.FLOAT, np.float64: tp.DOUBLE}[to])

    def clip(self, x: str, lo: float, hi: float, dtype=np.float64) -> str:
        return self.op("Clip", x, self.const(lo, dtype), self.const(hi, dtype))

    def columns(self, x: str, start: int, stop: int) -> str:
        """``x[:, start:stop]``."""
        return self.op("Slice", x, self.const([start], np.int64), self.const([stop], np.int64),
                       self.const([1], np.int64))

    def add(self, *xs: str) -> str:
        out = xs[0]
        for x in xs[1:]:
            out = self.op("Add", out, x)
        return out

    def model(self, inputs, outputs, metadata: dict, doc: str = ""):
        """The ModelProto: ``inputs``/``outputs`` as (name, elem type, shape) with shape entries int or str."""
        h, tp = self.onnx.helper, self.onnx.TensorProto
        types = {np.float32: tp.FLOAT, np.float64: tp.DOUBLE}
        vi = [h.make_tensor_value_info(n, types[t], list(s)) for n, t, s in inputs]
        vo = [h.make_tensor_value_info(n, types[t], list(s)) for n, t, s in outputs]
        graph = h.make_graph(self.nodes, "hyperloop_controller", vi, vo, self.initializers, doc_string=doc)
        m = h.make_model(graph, opset_imports=[h.make_opsetid("", OPSET)], producer_name="hyperloop_env.agents.export")
        m.ir_version = 8  # onnxruntime >= 1.14 reads it
        h.set_model_props(m, {str(k): str(v) for k, v in metadata.items()})
        self.onnx.checker.check_model(m, full_check=True)
        return m


# --------------------------------------------------------------------------- corner algebra


def corner_matrix(block: np.ndarray, n_corners: int) -> np.ndarray:
    """``kron(I_corners, block)``: one block per corner on the diagonal."""
    return np.kron(np.eye(n_corners), np.asarray(block, dtype=np.float64))


def corner_selector(n_obs: int, block_indices: np.ndarray, S: np.ndarray) -> np.ndarray:
    """(n_obs, n_corners n_m): ``obs @ it`` gives each corner's ``S · obs[block]``, corner after corner."""
    idx = np.asarray(block_indices)
    n_c, n_b = idx.shape
    n_m = S.shape[0]
    out = np.zeros((n_obs, n_c * n_m))
    for c in range(n_c):
        for j in range(n_b):
            out[idx[c, j], c * n_m:(c + 1) * n_m] += S[:, j]
    return out


def _zeros_like_rows(g: GraphBuilder, x: str, n: int) -> str:
    """float64 zeros [batch, n], batch read from x's shape (not from its values: NaN stays out of the state)."""
    batch = g.op("Slice", g.op("Shape", x), g.const([0], np.int64), g.const([1], np.int64))
    shape = g.op("Concat", batch, g.const([n], np.int64), axis=0)
    value = g.onnx.numpy_helper.from_array(np.zeros(1, dtype=np.float64))
    return g.op("ConstantOfShape", shape, value=value)


# --------------------------------------------------------------------------- the controllers


def emit_realisation(g: GraphBuilder, r, obs64: str, first: str, n_obs: int, x_prev: str | None):
    """A :class:`baselines.base.DiscreteRealisation` (all corners): ``(action64 clipped, x_next or None)``."""
    n_c = r.block_indices.shape[0]
    n_x, n_m = r.B.shape if r.B.size else (r.A.shape[0], r.measurement_matrix.shape[0])
    if n_m == 0 and n_x == 0:  # passive: the zero action
        return _zeros_like_rows(g, obs64, 2 * n_c), None
    m = g.matmul(obs64, corner_selector(n_obs, r.block_indices, r.measurement_matrix))
    u = g.matmul(m, corner_matrix(r.D.T, n_c))
    x_next = None
    if n_x:
        x0 = g.matmul(m, corner_matrix(r.initial.T, n_c))
        x = g.op("Where", first, x0, x_prev)
        u = g.add(g.matmul(x, corner_matrix(r.C.T, n_c)), u)
    a = g.clip(u, -1.0, 1.0)
    if n_x:
        terms = [g.matmul(x, corner_matrix(r.A.T, n_c)), g.matmul(m, corner_matrix(r.B.T, n_c))]
        if np.any(r.F):
            terms.append(g.matmul(a, corner_matrix(r.F.T, n_c)))
        x_next = g.add(*terms)
    return a, x_next


def emit_lqg(g: GraphBuilder, ctrl, obs64: str, first: str, n_obs: int, x_prev: str):
    """:class:`baselines.lqg.LQGController`'s step (its ``_compute``, the damper projection included).

    State ``[ŝ of each corner, clip(u) of each corner]``, zeros at rest. Returns
    ``(action64 clipped, x_next)``.
    """
    k = ctrl.kalman
    idx = ctrl.channel_indices
    n_c, n_y = idx.shape
    n = k.A.shape[0]
    ns = n_c * n
    nx = ns + 2 * n_c
    x = g.op("Where", first, _zeros_like_rows(g, obs64, nx), x_prev)  # [ŝ of each corner, clip(u) of each]

    def over_state(per_estimate, per_action):
        """A (nx, k) matrix acting on [ŝ, u] from per-corner blocks (n, k') on ŝ and (2, k') on u."""
        return np.vstack([corner_matrix(per_estimate, n_c), corner_matrix(per_action, n_c)])

    y = g.matmul(obs64, corner_selector(n_obs, idx, np.eye(n_y)))
    prior = g.matmul(x, over_state(k.A.T, k.B.T))  # s⁻ = A ŝ + B u
    proj = ctrl.damper_projection
    if proj is not None:
        # all the projection's points at once: columns (corner, point), as LQGController._projection_offset
        P = len(proj.points)
        rate = np.zeros((n, 1))
        rate[[1, 3], 0] = [-1.0, 1.0]  # ż_s − ż_p
        rep = np.ones((1, P))
        v0 = g.matmul(x, over_state(rate @ rep, np.zeros((2, P))))
        v1 = g.matmul(prior, corner_matrix(rate @ rep, n_c))
        tcol = g.const(np.tile(np.asarray(proj.points, dtype=float), n_c)[None, :])
        v = g.op("Add", v0, g.op("Mul", tcol, g.op("Sub", v1, v0)))
        damper = np.zeros((2, 1))
        damper[1, 0] = proj.force_range_N
        u_c = g.matmul(x, over_state(np.zeros((n, P)), damper @ rep))
        if proj.lag_index is not None:
            lag = np.zeros((n, 1))
            lag[proj.lag_index, 0] = 1.0
            s_lag = g.matmul(x, over_state(lag @ rep, np.zeros((2, P))))
            decay = g.const(np.tile(np.asarray(proj.decay, dtype=float), n_c)[None, :])
            u_c = g.op("Add", u_c, g.op("Mul", g.op("Sub", s_lag, u_c), decay))
        f = g.op("Add", g.op("Mul", g.const(proj.damping_N_s_per_m), v), u_c)
        lo = g.op("Mul", g.const(proj.min_damping_N_s_per_m), v)
        hi = g.op("Mul", g.const(proj.max_damping_N_s_per_m), v)
        clipped = g.op("Min", g.op("Max", f, g.op("Min", lo, hi)), g.op("Max", lo, hi))  # np.clip's order
        # the mean over the points, times the offset's effect on the prediction
        mean_gam = corner_matrix(np.ones((P, 1)) @ np.asarray(k.damper_force_input)[None, :] / P, n_c)
        prior = g.op("Add", prior, g.matmul(g.op("Sub", clipped, f), mean_gam))
    innov = g.op("Sub", y, g.matmul(prior, corner_matrix(k.C.T, n_c)))
    s_new = g.op("Add", prior, g.matmul(innov, corner_matrix(k.M.T, n_c)))
    K = np.zeros((n, 2))
    K[:k.n_lqr] = ctrl.design.K.T
    u = g.op("Neg", g.matmul(s_new, corner_matrix(K, n_c)))
    a = g.clip(u, -1.0, 1.0)
    return a, g.op("Concat", s_new, a, axis=1)


def emit_preview(g: GraphBuilder, ctrl, obs64: str, first: str, n_obs: int, x_prev: str):
    """:class:`baselines.preview_control.PreviewLQR`'s step (``design_state``, ``-K X``, the damper's law).

    Uses :meth:`~baselines.preview_control.PreviewStateFeedback.feedback_terms`. State ``[w (the Wk
    filter's states, corner after corner), ż_s,prev (each corner), u_d (each corner: the damper's replayed
    lag)]``, zeros at rest. Returns
    ``(action64 clipped, x_next)``.
    """
    t = ctrl.feedback_terms()
    blk, prev_idx = t["block_indices"], t["preview_indices"]
    n_c = blk.shape[0]
    nw = t["wk_A"].shape[0]
    n = t["K"].shape[0]
    x = g.op("Where", first, _zeros_like_rows(g, obs64, n_c * (nw + 2)), x_prev)

    nwc = n_c * nw
    w, vs_prev, ud = g.columns(x, 0, nwc), g.columns(x, nwc, nwc + n_c), g.columns(x, nwc + n_c, nwc + 2 * n_c)

    def obs_cols(cols):  # (n_c, k) observation indices -> [batch, n_c k]
        cols = np.asarray(cols).reshape(n_c, -1)
        return g.matmul(obs64, corner_selector(n_obs, cols, np.eye(cols.shape[1])))

    vs = obs_cols(blk[:, 3])
    a_prev = g.op("Div", g.op("Sub", vs, vs_prev), g.const(t["control_dt_s"]))
    w = g.add(g.matmul(w, corner_matrix(t["wk_A"].T, n_c)), g.matmul(a_prev, corner_matrix(t["wk_B"][None, :], n_c)))
    w = g.op("Where", first, _zeros_like_rows(g, obs64, n_c * nw), w)
    ud = g.op("Where", first, _zeros_like_rows(g, obs64, n_c), ud)
    # X = [z_p − z_t, ż_p, z_s − z_t, ż_s, (F_a), (u_d), w, preview − z_t] per corner: the observation's part is one
    # linear map (the differences with z_t are ±1 coefficients, exact as the subtractions), then w and u_d
    rows = [[(0, 1.0), (4, -1.0)], [(1, 1.0)], [(2, 1.0), (4, -1.0)], [(3, 1.0)]]
    if t["has_fa"]:
        rows.append([(5, 1.0)])
    ud_slot = len(rows) if t["has_ud"] else None
    if len(rows) + (ud_slot is not None) != len(t["mech_states"]):
        raise ValueError(f"preview design state {t['mech_states']} is not the one this exporter knows")
    n_prev = prev_idx.shape[1]
    M = np.zeros((n_obs, n_c * n))
    for c in range(n_c):
        for j, terms in enumerate(rows):
            for col, coef in terms:
                M[blk[c, col], c * n + j] += coef
        p0 = t["preview_slice"][0]
        for i in range(n_prev):
            M[prev_idx[c, i], c * n + p0 + i] += 1.0
            M[blk[c, 4], c * n + p0 + i] -= 1.0
    Xs = [g.matmul(obs64, M), g.matmul(w, corner_matrix(np.eye(nw, n, t["filter_slice"][0]), n_c))]
    if ud_slot is not None:
        Xs.append(g.matmul(ud, corner_matrix(np.eye(1, n, ud_slot), n_c)))
    X = g.add(*Xs)
    act = g.op("Neg", g.matmul(X, corner_matrix(t["K"][:, None], n_c)))
    v = g.matmul(X, corner_matrix(t["v_damper"][:, None], n_c))
    a_d = g.clip(g.op("Div", g.op("Mul", g.const(t["damper_gain"]), v), g.const(t["force_range_N"])), -1.0, 1.0)
    u_c = g.op("Mul", a_d, g.const(t["force_range_N"]))
    ud_next = g.op("Add", u_c, g.op("Mul", g.op("Sub", ud, u_c), g.const(t["lag_decay"])))
    out = g.add(g.matmul(act, corner_matrix(np.eye(1, 2, 0), n_c)), g.matmul(a_d, corner_matrix(np.eye(1, 2, 1), n_c)))
    a = g.clip(out, -1.0, 1.0)
    return a, g.op("Concat", w, vs, ud_next, axis=1)


# --------------------------------------------------------------------------- the learned part


def emit_normalizer(g: GraphBuilder, normalizer, x32: str) -> str:
    """:class:`agents.policy.ObsNormalizer`: float64 ``clip((x − mean)/sqrt(var + eps))``, then float32."""
    std = np.sqrt(normalizer.var + normalizer.epsilon)  # float64, correctly rounded as numpy's
    z = g.op("Div", g.op("Sub", g.cast(x32, np.float64), g.const(normalizer.mean)), g.const(std))
    return g.cast(g.clip(z, -normalizer.clip_obs, normalizer.clip_obs), np.float32)


def emit_mlp(g: GraphBuilder, layers, x32: str) -> str:
    """A sequence of torch ``Linear`` / ``Tanh`` / ``ReLU`` modules in float32 (ValueError for any other)."""
    import torch

    out = x32
    for layer in layers:
        if isinstance(layer, torch.nn.Linear):
            W = layer.weight.detach().cpu().numpy().astype(np.float32)
            b = (layer.bias.detach().cpu().numpy() if layer.bias is not None else np.zeros(W.shape[0])).astype(
                np.float32)
            out = g.op("Gemm", out, g.const(W, np.float32), g.const(b, np.float32), transB=1)
        elif isinstance(layer, torch.nn.Tanh):
            out = g.op("Tanh", out)
        elif isinstance(layer, torch.nn.ReLU):
            out = g.op("Relu", out)
        elif isinstance(layer, (torch.nn.Identity, torch.nn.Flatten)):
            continue
        elif isinstance(layer, torch.nn.Sequential):
            out = emit_mlp(g, list(layer), out)
        else:
            raise ValueError(f"cannot export the network layer {type(layer).__name__} (Linear, Tanh and ReLU are "
                             "supported)")
    return out


def emit_frame_stack(g: GraphBuilder, obs32: str, first: str, history: str, n_obs: int, n_stack: int):
    """``VecFrameStack``: ``(stacked [batch, n_obs n_stack], next history [batch, n_obs (n_stack − 1)])``; the
    history is zeros at an episode's start, the newest observation last."""
    h = g.op("Where", first, g.op("Mul", history, g.const(0.0, np.float32)), history)
    stacked = g.op("Concat", h, obs32, axis=1)
    return stacked, g.columns(stacked, n_obs, n_obs * n_stack)


# --------------------------------------------------------------------------- the state tensor


def decode_state(g: GraphBuilder, state32: str, start: int, n: int, precision: str) -> str:
    """The float64 controller state stored from column ``start`` (``n`` values; 2n columns when split)."""
    if precision == "split":
        hi = g.cast(g.columns(state32, start, start + n), np.float64)
        lo = g.cast(g.columns(state32, start + n, start + 2 * n), np.float64)
        return g.op("Add", hi, lo)
    return g.cast(g.columns(state32, start, start + n), np.float64)


def encode_state(g: GraphBuilder, x64: str, precision: str) -> str:
    """float32 columns holding ``x64`` (``[hi, lo]`` with ``hi = float32(x)``, ``lo = float32(x − hi)`` when split)."""
    hi = g.cast(x64, np.float32)
    if precision != "split":
        return hi
    lo = g.cast(g.op("Sub", x64, g.cast(hi, np.float64)), np.float32)
    return g.op("Concat", hi, lo, axis=1)
