"""Benchmark comparison of controllers (classical and learned) on seeded scenarios and on suites.

``python -m hyperloop_env.benchmark`` (:mod:`.cli`). The modules, each importing only those
listed after it: :mod:`.cli` (the command line), :mod:`.suite` (named conditions from a YAML
file, run and scored), :mod:`.leaderboard` (the suite's rows, ``leaderboard.md``/``.json``),
:mod:`.engine` (controllers x scenarios x seeds through the shared evaluator, serial or on a
pool), :mod:`.writer` (metrics files, figures, report.md), :mod:`.figures` (matplotlib
renderings), :mod:`.report` (what the report says, computed from the results).
"""

from hyperloop_env.benchmark.cli import build_parser, check_env_kwargs, main
from hyperloop_env.benchmark.engine import (
    BACKENDS,
    DEFAULT_CONTROLLERS,
    ModelSpec,
    evaluate_pair,
    evaluate_summary,
    load_model_policy,
    make_baseline,
    map_pairs,
    observation_label,
    out_of_distribution,
    run_benchmark,
)

__all__ = [
    "main", "build_parser", "check_env_kwargs", "run_benchmark", "evaluate_summary", "evaluate_pair", "map_pairs",
    "make_baseline", "load_model_policy", "observation_label", "out_of_distribution", "ModelSpec", "BACKENDS",
    "DEFAULT_CONTROLLERS",
]
