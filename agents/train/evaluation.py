"""The benchmark step: the agent's final benchmark beside the classical controllers, and ``--eval-only``.

The final benchmark (:func:`run_final_benchmark`, or on a suite :func:`run_final_suite`), its
console summary (:func:`print_summary`), and ``--eval-only`` (:func:`run_eval_only`).

The report is staged into an output directory the caller holds (the run directory, or
``--eval-only``'s directory of tool ``"benchmark"``), so it lands whole, is listed in that
directory's manifest, and replaces nothing the manifest does not list. It states whether
the evaluation seeds are disjoint from the seeds the agent was trained on, from the seeds
actually used (:func:`agents.train.rundir.seed_facts`).
"""

from __future__ import annotations

from pathlib import Path

from hyperloop_env.utils.outdir import OutputDir, OutputDirError

from .. import config as cfg
from ..policy import companion_files, detect_algo, load_policy
from .common import BASELINES, CLIError, warn
from .envs import complete_env_kwargs, parse_env_kwargs, probe_env, resolve_env_id
from .rundir import read_json_object, read_run, seed_facts, training_seeds_of


# --------------------------------------------------------------------------- benchmark


def run_final_benchmark(agent_name: str, agent_policy, env_id: str, hp: dict, seeds, scenarios, od: OutputDir,
                        training_seeds: list[int] | None, progress: bool = True,
                        training_seeds_complete: bool = True) -> dict | None:
    """The agent beside the classical controllers; the report is staged into ``od`` (held by the caller).

    ``training_seeds``: the seeds the agent was trained on (None: unknown), for the
    report's statement about held-out seeds.
    """
    bench = benchmark_module()
    if bench is None:
        return None
    env_kwargs = dict(hp["env_kwargs"])
    policies = {agent_name: agent_policy}
    for name in hp.get("benchmark_baselines") or BASELINES:
        try:
            policies[name] = bench.make_baseline(name, env_id, env_kwargs)
        except Exception as e:  # noqa: BLE001 - a missing baseline must not cost the agent's evaluation
            warn(f"skipping baseline {name!r}: {type(e).__name__}: {e}")
    facts = seed_facts(seeds, training_seeds, training_seeds_complete)
    if facts["seeds_disjoint_from_training"] is False:
        warn(f"benchmark seeds {facts['seeds_overlapping_training']} were training seeds too: the report says "
              "they are not held out")
    elif facts["seeds_disjoint_from_training"] is None:
        warn("the training seeds of this model are unknown: the report cannot say the benchmark seeds are held out")
    reference = "lead_pd" if "lead_pd" in policies else None
    print(f"benchmark: {', '.join(policies)} on {', '.join(scenarios)} x {len(seeds)} seeds "
          f"(lqr on observe='state': full-state feedback)", flush=True)
    try:
        return bench.run_benchmark(policies, env_id, env_kwargs, list(scenarios), list(seeds), od,
                                   reference=reference, progress=progress, extra_meta=facts)
    except OutputDirError as e:
        raise CLIError(str(e), code=1) from None


def run_final_suite(agent_name: str, model_path: Path, hp: dict, od: OutputDir, progress: bool = True,
                    env_id: str | None = None) -> dict | None:
    """The saved model beside the classical controllers on the suite ``hp["benchmark_suite"]``: the
    leaderboard (and the per-condition report) is staged into the run directory ``od``, with the
    learning curve of ``evaluations.csv`` (figures/learning_curve.png) against the baselines on the
    in-training evaluation's own episodes (``env_id``: the run's env, default the suite's)."""
    from hyperloop_env.benchmark import suite as suite_mod

    try:
        s = suite_mod.load_suite(hp["benchmark_suite"])
    except suite_mod.SuiteError as e:
        raise CLIError(f"benchmark_suite: {e}", code=1) from None
    print(f"benchmark: suite {s.name} ({len(s.conditions)} conditions x {len(s.conditions[0].seeds)} held-out "
          f"seeds): {agent_name} beside {', '.join(BASELINES)}", flush=True)
    try:
        import os

        # two worker processes where there are two CPUs: the suite in about half the time (same numbers)
        workers = min(os.cpu_count() or 1, 4)
        board = suite_mod.run_suite(s, list(BASELINES), {agent_name: str(model_path)}, out_dir=od, progress=progress,
                                    backend="local" if workers > 1 else "serial",
                                    max_workers=workers if workers > 1 else None)
    except OutputDirError as e:
        raise CLIError(str(e), code=1) from None
    _learning_curve(od, model_path.parent / "evaluations.csv", board, hp, env_id or s.env_id)
    print("\n".join(board["finding"]))
    print(f"wrote {model_path.parent / 'leaderboard.md'}, leaderboard.json, report.md")
    return board


#: the baselines drawn as lines in the learning curve
CURVE_BASELINES = ("passive", "lead_pd", "lqg", "mpc")


def _curve_baselines(hp: dict, env_id: str, board: dict) -> dict:
    """Each of :data:`CURVE_BASELINES`' Wk RMS on the episodes the in-training evaluation ran (its env arguments,
    scenarios and seeds), so that the lines compare with the curve: the suite's nominal condition has other
    seeds (there, LQG's 0.809 against 0.817 on the two default evaluation seeds). The suite's nominal figures
    if that cannot be evaluated (with a warning)."""
    from hyperloop_env.benchmark.engine import evaluate_summary, make_baseline

    seeds, scenarios = cfg.seed_list(hp["eval_seeds"]), list(hp["eval_scenarios"])
    try:
        return {name: evaluate_summary(make_baseline(name, env_id, hp["env_kwargs"]), env_id, hp["env_kwargs"],
                                       scenarios, seeds)["wk_rms_m_s2"] for name in CURVE_BASELINES}
    except Exception as e:  # noqa: BLE001 - a figure's reference lines must not cost the run its leaderboard
        warn(f"learning curve: baselines on the evaluation episodes failed ({type(e).__name__}: {e}); "
              "drawing the suite's nominal figures instead (other seeds)")
    nominal = board["condition_wk_rms_m_s2"]
    return {name: per["nominal"] for name, per in nominal.items() if "nominal" in per and name in CURVE_BASELINES}


def _learning_curve(od: OutputDir, csv_path: Path, board: dict, hp: dict, env_id: str) -> None:
    """figures/learning_curve.png from the in-training evaluations (when there are any)."""
    from hyperloop_env.benchmark.figures import plot_learning_curve as plot

    if not csv_path.is_file():
        return
    lines = _curve_baselines(hp, env_id, board)

    def build(d: Path):
        (d / "figures").mkdir(exist_ok=True)
        plot(csv_path, d / "figures" / "learning_curve.png", baselines=lines)

    try:
        od.stage(build)
    except (OSError, ValueError) as e:  # a figure must not cost the run its leaderboard
        warn(f"no learning-curve figure: {type(e).__name__}: {e}")


def print_summary(result: dict, agent_name: str):
    """Print the mean Wk RMS of every controller and scenario of a benchmark result (the agent starred)."""
    summ = result.get("summary", {})
    lines = []
    for ctrl, by_sc in summ.items():
        cells = []
        for sc, e in by_sc.items():
            wk = e.get("wk_rms_m_s2", {}).get("mean", float("nan"))
            cells.append(f"{sc} {wk:.3f}")
        mark = "*" if ctrl == agent_name else " "
        lines.append(f" {mark} {ctrl:>14}: " + ", ".join(cells))
    if lines:
        print("Wk-weighted RMS body acceleration [m/s^2], mean over seeds:")
        print("\n".join(lines))


def benchmark_module():
    """:mod:`hyperloop_env.benchmark`, or None (with a warning) if it cannot be imported."""
    try:
        from hyperloop_env import benchmark
    except ImportError as e:
        warn(f"hyperloop_env.benchmark is not importable ({e}); skipping evaluation")
        return None
    return benchmark


# --------------------------------------------------------------------------- --eval-only


def run_eval_only(args) -> int:
    """Benchmark a saved model into a new directory under ``--out`` (tool "benchmark"); trains nothing."""
    model_path = Path(args.eval_only)
    if model_path.is_dir():
        raise CLIError(f"--eval-only: expected a model .zip, got a directory: {model_path} (its model: "
                       f"{model_path / 'model.zip'})")
    if not model_path.is_file():
        raise CLIError(f"--eval-only: model file not found: {model_path}")
    files = companion_files(model_path)
    run_hp = None
    algo = args.algo
    env_id = None
    meta = {}
    if files["run_json"].is_file() and files["config"].is_file():
        try:
            algo_r, env_id, _, run_hp = read_run(files["run_dir"])
            algo = algo or algo_r
            meta = read_json_object(files["run_json"])
        except CLIError as e:
            warn(f"{e}; using the defaults")
    if algo is None:
        try:
            algo = detect_algo(model_path)
        except ValueError as e:
            raise CLIError(f"--eval-only: {e}") from None
    env_id = resolve_env_id(args.env or env_id)
    env_override = parse_env_kwargs(args.env_kwargs)
    try:
        if run_hp is not None:
            hp, sources = run_hp, {k: str(files["config"]) for k in run_hp}
            user = cfg.load_user_entry(env_id, args.config) if args.config else {}
            for k in user:
                sources[k] = str(args.config)
            hp = cfg.merge(hp, user)
            if env_override:
                hp = cfg.merge(hp, {"env_kwargs": env_override})
            hp = cfg.validate_hyperparams(algo, hp, sources)
        else:
            hp = cfg.load_hyperparams(algo, env_id, args.config,
                                      {"env_kwargs": env_override} if env_override else None, "--env-kwargs")
    except (ValueError, FileNotFoundError) as e:
        raise CLIError(str(e)) from None
    hp["env_kwargs"] = complete_env_kwargs(hp["env_kwargs"])
    probe_env(env_id, hp["env_kwargs"], "--env-kwargs / the run's config").close()
    # under --out (runs/), never beside the model: the shipped one lives in the package
    out = Path(args.out) / (args.name or f"eval_{files['run_dir'].name}_{model_path.stem}")
    od = OutputDir(out, "benchmark", overwrite=args.overwrite)
    try:
        od.check()
    except OutputDirError as e:
        raise CLIError(str(e)) from None
    try:
        policy = load_policy(model_path, env_id=env_id, env_kwargs=hp["env_kwargs"], device=args.device, algo=algo,
                             hyperparams=hp, torch_threads=args.threads,
                             without_normalization=args.without_normalization)
    except (FileNotFoundError, ValueError, OSError) as e:
        raise CLIError(f"--eval-only: {e}") from None
    seeds = args.eval_seeds or cfg.seed_list(hp["benchmark_seeds"])
    scenarios = args.scenarios or hp["benchmark_scenarios"]
    training_seeds, complete = training_seeds_of(meta, hp["n_envs"]) if meta else (None, False)
    try:
        with od:
            result = run_final_benchmark(algo + ("_residual" if hp["residual"] else ""), policy, env_id, hp, seeds,
                                         scenarios, od, training_seeds, progress=not args.no_progress,
                                         training_seeds_complete=complete)
    except OutputDirError as e:
        raise CLIError(str(e)) from None
    if result is None:
        return 1
    print_summary(result, algo)
    print(f"wrote {out / 'report.md'}, {out / 'metrics.json'}, {out / 'metrics.csv'}")
    return 0

