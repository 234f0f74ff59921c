"""``python -m hyperloop_env.analysis {frequency,robustness}``: the command line of the analysis.

``frequency --controller NAME | --model PATH --out DIR`` writes DIR/transmissibility.csv, margins.csv,
frequency.json, report.md and figures/ (:mod:`hyperloop_env.analysis.frequency`); ``robustness ...``
writes DIR/robustness.csv and figures/robustness.png (:mod:`hyperloop_env.analysis.robustness`). Every
argument is checked, the controllers built and the models loaded, before any sweep runs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from hyperloop_env import POD_ID, plugins
from hyperloop_env.analysis import robustness as rob
from hyperloop_env.analysis.policies import controller_policy, model_policy
from hyperloop_env.analysis.report import frequency_markdown, slug, write_frequency_files, write_robustness_files
from hyperloop_env.analysis.sweep import (
    DEFAULT_AMPLITUDE_M,
    DEFAULT_F_MAX_HZ,
    DEFAULT_F_MIN_HZ,
    MAX_FREQUENCIES,
    plan_sweep,
)
from hyperloop_env.envs.core import SCENARIOS
from hyperloop_env.metrics.evaluation import EVAL_SEED_BASE
from hyperloop_env.utils.cli import bounded_int
from hyperloop_env.utils.outdir import HELP_TEXT as _OUT_HELP
from hyperloop_env.utils.outdir import OutputDir, OutputDirError

#: ceilings of the counts (checked while parsing)
MAX_ROBUSTNESS_SEEDS = 100
MAX_ERRORS = 41
#: the longest settle or fitting window [s] (the sweep env keeps every step of every frequency)
MAX_WINDOW_S = 200.0
#: the largest guideway amplitude [m] (the air gap is 36 mm)
MAX_AMPLITUDE_M = 0.01
TOOL = "analysis"


def _finite(flag: str, lo: float, hi: float):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} must be a number, got {text!r}") from None
        if not (math.isfinite(v) and lo < v <= hi):
            raise argparse.ArgumentTypeError(f"{flag} must be in ({lo:g}, {hi:g}], got {text!r}")
        return v
    return parse


def _add_common(p):
    p.add_argument("--controller", action="append", default=[], metavar="NAME[,NAME...]",
                   help="registered controller(s) (hyperloop_env.plugins: passive, lead, lead_pd, skyhook, lqr, "
                        "lqg, preview_lqr, mpc, ...); repeatable or comma-separated")
    p.add_argument("--model", action="append", default=[], metavar="[NAME=]PATH.zip",
                   help="a trained model (repeatable; NAME=PATH names its rows)")
    p.add_argument("--without-normalization", action="store_true",
                   help="the --model(s) were trained without VecNormalize")
    p.add_argument("--env", default=POD_ID, help=f"env id (default {POD_ID}; the analysis is for the pod)")
    p.add_argument("--env-kwargs", default="{}", help="JSON dict of env arguments the controllers are built for")
    p.add_argument("--out", required=True, help="output directory. " + _OUT_HELP)
    p.add_argument("--overwrite", action="store_true",
                   help="replace the files a previous analysis listed in --out's manifest (never other files)")
    p.add_argument("--quick", action="store_true", help="a coarse, fast run (see each subcommand)")
    p.add_argument("--no-progress", action="store_true")


def build_parser():
    p = argparse.ArgumentParser(prog="python -m hyperloop_env.analysis",
                                description="Frequency response and robustness of any controller, classical or "
                                            "learned, on the nonlinear pod.")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("frequency", help="stepped-sine transmissibility (and, for linear controllers, "
                                         "python-control's and the margins)")
    _add_common(f)
    f.add_argument("--f-min", type=_finite("--f-min", 0.0, 99.0), default=DEFAULT_F_MIN_HZ,
                   help=f"lowest frequency [Hz] (default {DEFAULT_F_MIN_HZ:g})")
    f.add_argument("--f-max", type=_finite("--f-max", 0.0, 99.0), default=DEFAULT_F_MAX_HZ,
                   help=f"highest frequency [Hz] (default {DEFAULT_F_MAX_HZ:g}; below the control Nyquist)")
    f.add_argument("--frequencies", type=bounded_int("--frequencies", MAX_FREQUENCIES), default=None,
                   help=f"number of log-spaced frequencies (default 30, --quick 12; at most {MAX_FREQUENCIES})")
    f.add_argument("--amplitude", type=_finite("--amplitude", 0.0, MAX_AMPLITUDE_M), default=DEFAULT_AMPLITUDE_M,
                   help=f"guideway sine amplitude [m] (default {DEFAULT_AMPLITUDE_M:g}; at most {MAX_AMPLITUDE_M:g})")
    f.add_argument("--settle", type=_finite("--settle", 0.0, MAX_WINDOW_S), default=None,
                   help="seconds before the fit (default 3, --quick 2)")
    f.add_argument("--window", type=_finite("--window", 0.0, MAX_WINDOW_S), default=None,
                   help="seconds fitted: the whole periods of each frequency that fit (default 10, --quick "
                        "1/f_min); at least one period of --f-min")
    f.add_argument("--sensor-noise", type=_finite("--sensor-noise", -1e-300, 1e6), default=0.0,
                   help="scale on the sensors' noise during the sweep (default 0: noise-free readings, a "
                        "deterministic response; the controllers are built for the env as given)")
    f.set_defaults(subparser=f)
    r = sub.add_parser("robustness", help="Wk r.m.s. against each model parameter's error")
    r.set_defaults(subparser=r)
    _add_common(r)
    r.add_argument("--parameters", default=",".join(rob.PARAMETERS),
                   help=f"comma-separated, from {', '.join(rob.PARAMETERS)} (default all)")
    r.add_argument("--errors", default=None,
                   help="comma-separated errors [%%], each in (-100, 100], written --errors=-30,0,30 (with '=': "
                        "the list starts with a minus) (default -30,-20,-10,0,10,20,30; --quick -30,0,30)")
    r.add_argument("--seeds", type=bounded_int("--seeds", MAX_ROBUSTNESS_SEEDS), default=None,
                   help=f"held-out evaluation seeds from {EVAL_SEED_BASE:,} (default {rob.DEFAULT_SEEDS}, --quick "
                        f"{rob.QUICK_SEEDS}; at most {MAX_ROBUSTNESS_SEEDS})")
    r.add_argument("--scenario", default="roughness", choices=SCENARIOS, help="the track (default roughness)")
    return p


def _policies(parser, args, env_kwargs):
    """The controllers and models, built (and checked) before any work."""
    names = [n for spec in args.controller for n in spec.split(",") if n]
    out, seen = [], set()
    for n in names:
        try:
            plugins.controller_entry(n)
        except ValueError as e:
            parser.error(f"--controller: {e}")
        if n in seen:
            parser.error(f"--controller {n} given twice")
        seen.add(n)
    opts = {"without_normalization": True} if args.without_normalization else {}
    models = []
    for spec in args.model:
        name, _, path = spec.rpartition("=")
        name = name or Path(path).stem
        if name in seen:
            parser.error(f"two rows are named {name!r}: name the model with NAME=PATH")
        seen.add(name)
        if not Path(path).is_file():
            parser.error(f"--model: model file not found: {path}")
        models.append((name, path))
    if not names and not models:
        parser.error("nothing to analyse: give --controller NAME and/or --model PATH")
    for n in names:
        try:
            out.append(controller_policy(n, args.env, env_kwargs))
        except (TypeError, ValueError) as e:
            parser.error(f"--controller {n}: cannot be built for {args.env} with {env_kwargs}: {e}")
    for name, path in models:
        try:
            out.append(model_policy(path, args.env, env_kwargs, row_name=name, **opts))
        except (FileNotFoundError, ValueError, OSError) as e:
            parser.error(f"cannot load model {path!r}: {e}")
    return out


def _env_kwargs(parser, args) -> dict:
    import gymnasium as gym

    import hyperloop_env  # noqa: F401  (registers the ids)

    if args.env not in gym.registry:
        ids = sorted(k for k in gym.registry if k.startswith("hyperloop_env/"))
        parser.error(f"unknown env id {args.env!r}; registered: {', '.join(ids)}")
    try:
        kw = json.loads(args.env_kwargs)
        if not isinstance(kw, dict):
            raise ValueError
    except ValueError:
        parser.error(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    try:
        env = gym.make(args.env, **kw)
    except (TypeError, ValueError) as e:
        parser.error(f"--env-kwargs: {e}")
    try:
        if env.unwrapped.core.n_corners != 2:
            parser.error(f"--env {args.env}: the analysis is for the pod (two corners, heave and pitch)")
    finally:
        env.close()
    return kw


def _say(enabled: bool):
    return (lambda *a: print("analysis:", *a, file=sys.stderr, flush=True)) if enabled else None


def main_frequency(parser, args) -> int:
    quick = args.quick
    n = args.frequencies or (12 if quick else 30)
    if n < 2:
        parser.error("--frequencies must be at least 2")
    if not args.f_min < args.f_max:
        parser.error(f"--f-min {args.f_min:g} must be below --f-max {args.f_max:g}")
    window = args.window if args.window is not None else (1.0 / args.f_min if quick else max(10.0, 1.0 / args.f_min))
    settle = args.settle if args.settle is not None else (2.0 if quick else 3.0)
    env_kwargs = _env_kwargs(parser, args)
    dt = float(env_kwargs.get("control_dt_s", 0.005))
    try:
        plan = plan_sweep(args.f_min, args.f_max, n, args.amplitude, dt, window, settle)
    except ValueError as e:
        parser.error(str(e))
    try:
        OutputDir(args.out, TOOL, overwrite=args.overwrite).check()
    except OutputDirError as e:
        print(f"analysis: error: {e}", file=sys.stderr)
        return 2
    policies = _policies(parser, args, env_kwargs)
    from hyperloop_env.analysis.frequency import analyse_frequency

    say = _say(not args.no_progress)
    analysis = analyse_frequency(policies, args.env, env_kwargs, plan, sensor_noise=args.sensor_noise,
                                 progress=(lambda name: say(f"stepped sine of {name}")) if say else None)

    def build(d):
        write_frequency_files(d, analysis, per_controller=len(policies) > 1)
        figs = {c.name: (f"figures/transmissibility_{slug(c.name)}.png" if len(policies) > 1
                         else "figures/transmissibility.png") for c in analysis.controllers}
        md = frequency_markdown(analysis, figs, "#")
        md += "\nGain of each output (stepped sine and linear model): ![gain](figures/transmissibility_gain.png)\n"
        (Path(d) / "report.md").write_text(md)

    try:
        with OutputDir(args.out, TOOL, overwrite=args.overwrite) as od:
            files = od.stage(build)
    except OutputDirError as e:
        print(f"analysis: error: {e}", file=sys.stderr)
        return 2
    print(f"analysis: wrote {len(files)} files to {Path(args.out).resolve()} (transmissibility.csv, margins.csv, "
          "report.md, figures/)")
    return 0


def main_robustness(parser, args) -> int:
    pars = [p for p in args.parameters.split(",") if p]
    bad = [p for p in pars if p not in rob.PARAMETERS]
    if bad or not pars:
        parser.error(f"--parameters: unknown {bad or pars}; choose from {', '.join(rob.PARAMETERS)}")
    if args.errors is None:
        errors = list(rob.QUICK_ERRORS_PCT if args.quick else rob.DEFAULT_ERRORS_PCT)
    else:
        try:
            errors = [float(e) for e in args.errors.split(",") if e.strip()]
        except ValueError:
            parser.error(f"--errors must be comma-separated numbers [%], got {args.errors!r}")
        if not errors or not all(math.isfinite(e) and -100 < e <= 100 for e in errors):
            parser.error(f"--errors: each error must be in (-100, 100] %, got {args.errors!r}")
    errors = sorted(set(errors))
    if len(errors) > MAX_ERRORS:
        parser.error(f"--errors: {len(errors)} errors is more than the limit of {MAX_ERRORS} (each is an evaluation)")
    n_seeds = args.seeds or (rob.QUICK_SEEDS if args.quick else rob.DEFAULT_SEEDS)
    seeds = list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + n_seeds))
    env_kwargs = _env_kwargs(parser, args)
    for p in pars:  # every perturbed env can be built: checked before any work
        for e in errors:
            try:
                rob.integrable_env_kwargs(args.env, rob.perturbed_env_kwargs(env_kwargs, p, e))
            except (TypeError, ValueError) as ex:
                parser.error(f"--parameters {p} at {e:+g} %: the env refuses it: {ex}")
    try:
        OutputDir(args.out, TOOL, overwrite=args.overwrite).check()
    except OutputDirError as e:
        print(f"analysis: error: {e}", file=sys.stderr)
        return 2
    policies = _policies(parser, args, env_kwargs)
    say = _say(not args.no_progress)
    rows = []
    for pol in policies:
        rows += rob.robustness_rows(pol, args.env, pars, errors, seeds, args.scenario,
                                    progress=(lambda p, e, n=pol.name: say(f"{n}: {p} {e:+g} %")) if say else None)
    try:
        with OutputDir(args.out, TOOL, overwrite=args.overwrite) as od:
            files = od.stage(lambda d: write_robustness_files(d, rows))
    except OutputDirError as e:
        print(f"analysis: error: {e}", file=sys.stderr)
        return 2
    print(f"analysis: wrote {len(files)} files to {Path(args.out).resolve()} (robustness.csv, figures/robustness.png)")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "frequency":  # the subcommand's own parser, for its errors
        return main_frequency(args.subparser, args)
    return main_robustness(args.subparser, args)
