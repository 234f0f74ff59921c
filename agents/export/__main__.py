"""``python -m agents.export``: export a controller to ONNX, check its parity, time its control step.

Export (one graph of the whole controller, docs/export.md)::

    python -m agents.export MODEL.zip --out controller.onnx [--env ID] [--env-kwargs JSON]
    python -m agents.export --controller lqg --env-kwargs '{"sensor_noise": 10.0}' --out lqg.onnx

Latency (one control step at batch 1 on one CPU thread; ``.onnx`` through onnxruntime, a model zip or
a controller name through its Python ``predict``)::

    python -m agents.export --latency controller.onnx [--latency lqg --latency mpc ...] [--json FILE]

Parity (the graph against the Python controller over whole episodes of suite conditions)::

    python -m agents.export --parity MODEL.zip|NAME [--conditions nominal,speed_50] [--seeds-per-condition 2]

Every argument is checked before any work.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

import hyperloop_env
from hyperloop_env.utils.cli import bounded_int
from hyperloop_env.utils.io import atomic_write_bytes
from hyperloop_env.utils.outdir import OutputDirError, check_output_file

from .deps import require_onnx, require_onnxruntime
from .graph import STATE_PRECISIONS

#: ceiling of --steps / --seeds-per-condition
MAX_STEPS = 1_000_000


def _json_dict(flag):
    def parse(text):
        try:
            d = json.loads(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a JSON object, got {text!r}") from None
        if not isinstance(d, dict):
            raise argparse.ArgumentTypeError(f"{flag} must be a JSON object, got {text!r}")
        return d
    return parse


def build_parser():
    p = argparse.ArgumentParser(prog="python -m agents.export", description=(
        "Export a trained model or a classical controller to one ONNX graph (obs, state) -> (action, next_state); "
        "time one control step; check the graph against the Python controller."))
    p.add_argument("model", nargs="?", default=None, metavar="MODEL.zip", help="a trained SB3 model zip to export")
    p.add_argument("--controller", default=None, metavar="NAME",
                   help="export a registered classical controller instead (passive, lead, lead_pd, skyhook, lqr, "
                        "lqr_default, lqg, preview_lqr; mpc is refused: its OSQP solve is no static graph)")
    p.add_argument("--options", type=_json_dict("--options"), default=None,
                   help="with --controller: options for its factory (JSON object)")
    p.add_argument("--env", default=hyperloop_env.POD_ID, help="env id (default %(default)s)")
    p.add_argument("--env-kwargs", type=_json_dict("--env-kwargs"), default={},
                   help="env arguments (JSON object) of the condition the controller is exported for: a residual's "
                        "base and a classical controller are designed for it, as the benchmark builds them")
    p.add_argument("--out", default=None, metavar="FILE.onnx", help="the graph to write")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out / --json file")
    p.add_argument("--precision", choices=STATE_PRECISIONS, default="split",
                   help="how the float64 filter state is kept in the float32 state tensor: 'split' (two float32 "
                        "per value, the float64 recursion kept; default) or 'float32' (rounded each step)")
    p.add_argument("--latency", action="append", default=[], metavar="FILE.onnx|MODEL.zip|NAME",
                   help="time one control step (repeatable): an .onnx through onnxruntime, a model zip or a "
                        "controller name through its Python predict")
    p.add_argument("--steps", type=bounded_int("--steps", MAX_STEPS), default=2000,
                   help="with --latency: timed control steps (default %(default)s, after 200 untimed ones)")
    p.add_argument("--json", default=None, metavar="FILE.json", help="with --latency or --parity: also write the "
                                                                     "results as JSON")
    p.add_argument("--parity", default=None, metavar="MODEL.zip|NAME",
                   help="check the exported graph against the Python controller over whole episodes of suite "
                        "conditions (each exported for its condition)")
    p.add_argument("--suite", default="standard", help="with --parity: the suite (default %(default)s)")
    p.add_argument("--conditions", default=None, help="with --parity: comma-separated conditions (default: all)")
    p.add_argument("--seeds-per-condition", type=bounded_int("--seeds-per-condition", 100), default=1,
                   help="with --parity: seeds of each condition (default %(default)s)")
    return p


def _check_deps(parser):
    try:
        require_onnx()
        require_onnxruntime()
    except ImportError as e:
        parser.error(str(e))


def _check_env(parser, args):
    import gymnasium as gym

    if args.env not in gym.registry:
        parser.error(f"unknown env id {args.env!r}; registered: "
                     f"{', '.join(sorted(k for k in gym.registry if k.startswith('hyperloop_env/')))}")
    try:
        gym.make(args.env, **args.env_kwargs).close()
    except (TypeError, ValueError) as e:
        parser.error(f"--env-kwargs: {e}")


def _check_source(parser, source: str, flag: str, allow_onnx: bool = False):
    """A model path (must exist, .zip or .onnx where allowed) or a registered controller name."""
    from hyperloop_env import plugins

    p = Path(source)
    suffixes = (".zip", ".onnx") if allow_onnx else (".zip",)
    if p.suffix.lower() in (".zip", ".onnx") or os.sep in source or p.exists():
        if not p.is_file():
            parser.error(f"{flag}: model file not found: {source}")
        if p.suffix.lower() not in suffixes:
            parser.error(f"{flag}: {source} is not a {' or '.join(suffixes)} file")
        return
    try:
        plugins.controller_entry(source)
    except ValueError as e:
        parser.error(f"{flag}: {e}")


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    modes = [m for m, on in (("export", args.model is not None or args.controller is not None),
                             ("--latency", bool(args.latency)), ("--parity", args.parity is not None)) if on]
    if len(modes) != 1:
        parser.error("give one of: MODEL.zip / --controller NAME (export, with --out), --latency, --parity"
                     + (f" (got {', '.join(modes)})" if modes else ""))
    _check_deps(parser)
    _check_env(parser, args)
    json_out = None
    if args.json is not None:
        if modes[0] == "export":
            parser.error("--json goes with --latency or --parity")
        try:
            json_out = check_output_file(args.json, args.overwrite, "--json")
        except OutputDirError as e:
            parser.error(str(e))
    if modes[0] == "export":
        return _export(parser, args)
    if modes[0] == "--latency":
        return _latency(parser, args, json_out)
    return _parity(parser, args, json_out)


def _export(parser, args) -> int:
    from .build import NOT_EXPORTABLE, export_controller, export_model

    if args.model is not None and args.controller is not None:
        parser.error("give MODEL.zip or --controller NAME, not both")
    if args.out is None:
        parser.error("export needs --out FILE.onnx")
    out = Path(args.out)
    if out.suffix.lower() != ".onnx":
        parser.error(f"--out must name a .onnx file, got {args.out!r}")
    try:
        check_output_file(out, args.overwrite, "--out")
    except OutputDirError as e:
        parser.error(str(e))
    if args.model is not None:
        if args.options:
            parser.error("--options go with --controller")
        p = Path(args.model)
        if not p.is_file():
            parser.error(f"model file not found: {args.model}")
        if p.suffix.lower() != ".zip":
            parser.error(f"{args.model} is not a model zip (.zip); to export a classical controller use --controller")
    else:
        from hyperloop_env import plugins

        try:
            plugins.controller_entry(args.controller)
        except ValueError as e:
            parser.error(str(e))
        if args.controller in NOT_EXPORTABLE:
            parser.error(NOT_EXPORTABLE[args.controller])
    try:
        if args.model is not None:
            proto, _ = export_model(args.model, args.env, args.env_kwargs, precision=args.precision)
        else:
            proto, _ = export_controller(args.controller, args.env, args.env_kwargs, args.options,
                                         precision=args.precision)
    except (FileNotFoundError, ValueError) as e:  # NotExportable included
        print(f"agents.export: error: {e}", file=sys.stderr)
        return 2
    atomic_write_bytes(out, proto.SerializeToString())
    meta = {p.key: p.value for p in proto.metadata_props}
    print(f"wrote {out}: n_obs={meta['n_obs']}, n_act={meta['n_act']}, n_state={meta['n_state']} "
          f"({meta['state_precision']}), control step {float(meta['control_dt_s']) * 1e3:g} ms; {meta['controller']}")
    return 0


def _latency(parser, args, json_out) -> int:
    from .latency import TARGET_P99_MS, format_table, onnx_latency, python_latency

    for t in args.latency:
        _check_source(parser, t, "--latency", allow_onnx=True)
    results = []
    for t in args.latency:
        if t.lower().endswith(".onnx"):
            r = onnx_latency(t, args.env_kwargs or None, steps=args.steps)
        else:
            r = python_latency(t, args.env, args.env_kwargs, steps=args.steps, options=args.options)
        results.append(r)
        print(f"{t}: p50 {r.p50_ms:.3f} ms, p99 {r.p99_ms:.3f} ms, max {r.max_ms:.3f} ms wall clock; CPU p99 "
              f"{r.cpu_p99_ms:.3f} ms ({r.runtime}, {r.steps} steps; control step {r.control_dt_ms:g} ms)", flush=True)
    print()
    print(format_table(results))
    print(f"\n(target for a shipped learned policy's exported step: p99 < {TARGET_P99_MS} ms)")
    if json_out is not None:
        atomic_write_bytes(json_out, json.dumps([dataclasses.asdict(r) for r in results], indent=2).encode())
    return 0


def _parity(parser, args, json_out) -> int:
    from .build import NOT_EXPORTABLE, NotExportable
    from .parity import PARITY_TOLERANCE, suite_parity

    _check_source(parser, args.parity, "--parity")
    if args.parity in NOT_EXPORTABLE:
        parser.error(NOT_EXPORTABLE[args.parity])
    conditions = None if args.conditions is None else [c for c in args.conditions.split(",") if c]
    try:
        from hyperloop_env.benchmark.suite import load_suite

        names = [c.name for c in load_suite(args.suite).conditions]
    except (ValueError, OSError) as e:
        parser.error(f"--suite: {e}")
    if conditions is not None:
        bad = [c for c in conditions if c not in names]
        if bad:
            parser.error(f"--conditions: unknown {bad}; choose from {', '.join(names)}")

    def show(r):
        print(f"{r.condition:>24} {r.scenario:>16}: max |Δaction| {r.max_abs_diff:.2e} over {r.steps} steps "
              f"(n_state {r.n_state}) {'ok' if r.ok else 'ABOVE ' + format(PARITY_TOLERANCE, 'g')}", flush=True)

    try:
        results = suite_parity(args.parity, args.suite, conditions, args.seeds_per_condition, args.options,
                               args.precision, progress=show)
    except NotExportable as e:
        print(f"agents.export: error: {e}", file=sys.stderr)
        return 2
    if json_out is not None:
        atomic_write_bytes(json_out, json.dumps([dataclasses.asdict(r) for r in results], indent=2).encode())
    return 0 if all(r.ok for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
