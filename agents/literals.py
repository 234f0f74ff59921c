"""Zoo-style literal strings of a config, parsed as data: nothing in a config is ever evaluated.

rl-baselines3-zoo writes ``policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"`` and
``normalize: "{'norm_obs': True}"`` and evaluates them; here :func:`parse_literal` reads such a
string with :func:`ast.parse` and walks the tree, accepting only this grammar::

    value := constant                      # 3, -2.0, 1e-5, 'step', True, False, None
           | - number | + number           # a signed number (no other arithmetic)
           | [value, ...] | (value, ...)   # a list, a tuple
           | {constant: value, ...}        # a mapping with constant keys
           | dict(name=value, ...)         # keyword arguments only, no *args / **kwargs
           | one of ALLOWED_NAMES          # e.g. nn.ReLU, th.nn.Tanh, torch.optim.Adam

Anything else (a call of any other function, an attribute outside :data:`ALLOWED_NAMES`, a
subscript, an operator, a lambda, a comprehension, ...) is refused with a ``ValueError`` naming the
key and what was refused, before anything runs. A name is looked up in torch only once the whole
string has been checked.
"""

from __future__ import annotations

import ast

__all__ = ["ALLOWED_NAMES", "MAX_LITERAL_CHARS", "parse_literal"]

_ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Softplus", "SELU", "Mish", "ReLU6",
                "Hardtanh", "Identity")
_OPTIMIZERS = ("Adam", "AdamW", "RMSprop", "SGD")

#: the dotted names a literal may use (torch's activation modules and optimizers, under the zoo's aliases
#: ``nn``, ``th`` and ``torch``), with the torch attribute path each one means
ALLOWED_NAMES: dict[str, tuple[str, ...]] = {
    **{f"{prefix}{a}": ("nn", a) for a in _ACTIVATIONS for prefix in ("nn.", "th.nn.", "torch.nn.")},
    **{f"{prefix}{o}": ("optim", o) for o in _OPTIMIZERS for prefix in ("th.optim.", "torch.optim.")},
}

#: the longest literal string read (a policy_kwargs string of the shipped configs has some 70 characters)
MAX_LITERAL_CHARS = 10_000


class _Refused(Exception):
    pass


def _short(text: str) -> str:
    return repr(text) if len(text) <= 200 else repr(text[:200]) + "..."


def _dotted(node) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def _value(node):
    """The value of ``node`` under the grammar above; torch names as ``_Name`` placeholders."""
    if isinstance(node, ast.Constant):
        if isinstance(node.value, (int, float, str, bool, type(None))):
            return node.value
        raise _Refused(f"the constant {node.value!r}")
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) \
            and isinstance(node.operand, ast.Constant) and isinstance(node.operand.value, (int, float)) \
            and not isinstance(node.operand.value, bool):
        return -node.operand.value if isinstance(node.op, ast.USub) else node.operand.value
    if isinstance(node, ast.List):
        return [_value(e) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_value(e) for e in node.elts)
    if isinstance(node, ast.Dict):
        out = {}
        for k, v in zip(node.keys, node.values):
            if k is None or not isinstance(k, ast.Constant) or not isinstance(k.value, (str, int)):
                raise _Refused("a mapping key that is not a string or an integer")
            out[k.value] = _value(v)
        return out
    if isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id == "dict"):
            raise _Refused(f"the call of {_dotted(node.func) or ast.unparse(node.func)!r} (only dict(...) is read)")
        if node.args or any(kw.arg is None for kw in node.keywords):
            raise _Refused("dict(...) with positional or ** arguments (only dict(name=value, ...) is read)")
        return {kw.arg: _value(kw.value) for kw in node.keywords}
    if isinstance(node, (ast.Name, ast.Attribute)):
        name = _dotted(node)
        if name in ALLOWED_NAMES:
            return _Name(name)
        raise _Refused(f"the name {name or ast.unparse(node)!r} (allowed: torch's activation modules and optimizers "
                       f"such as nn.ReLU, nn.Tanh, th.optim.Adam)")
    raise _Refused(f"{ast.unparse(node)!r} ({type(node).__name__}: not a literal)")


class _Name:
    def __init__(self, name: str):
        self.name = name


def _resolve(v):
    if isinstance(v, _Name):
        import torch

        obj = torch
        for part in ALLOWED_NAMES[v.name]:
            obj = getattr(obj, part)
        return obj
    if isinstance(v, list):
        return [_resolve(x) for x in v]
    if isinstance(v, tuple):
        return tuple(_resolve(x) for x in v)
    if isinstance(v, dict):
        return {k: _resolve(x) for k, x in v.items()}
    return v


def parse_literal(text: str, key: str):
    """The data a zoo-style literal ``text`` (of config key ``key``) stands for; ``ValueError`` naming ``key``
    and what was refused for anything outside the grammar of this module. Nothing in ``text`` is run."""
    if len(text) > MAX_LITERAL_CHARS:
        raise ValueError(f"{key}: expected a literal of at most {MAX_LITERAL_CHARS} characters, got "
                         f"{len(text)} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except (SyntaxError, ValueError, RecursionError, MemoryError) as e:
        msg = e.msg if isinstance(e, SyntaxError) else type(e).__name__
        raise ValueError(f"{key}: expected a literal such as 'dict(net_arch=[64, 64])', got {_short(text)} ({msg})") \
            from None
    try:
        value = _value(tree.body)
    except _Refused as e:
        raise ValueError(f"{key}: refused {_short(text)}: it holds {e}; a config value is read as data (numbers, "
                         f"strings, lists, dict(...), nn.<activation>), never run") from None
    except RecursionError:
        raise ValueError(f"{key}: refused {_short(text)}: nested too deeply") from None
    return _resolve(value)
