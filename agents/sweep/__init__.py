"""Seed and algorithm sweeps of ``train.py`` on Ray or a local process pool, with one aggregated report.

::

    python -m agents.sweep --algo sac,ppo --seeds 0-9 --backend ray [--address auto|HOST:PORT]
        [--cpus-per-trial N] [--max-retries 1] --out DIR --name SWEEP
        [--overwrite] [--env ID --timesteps N --config PATH --env-kwargs JSON --n-envs N --eval-seeds S
         --scenarios A,B --no-benchmark]

(``train.py`` hands its command line here when it holds a sweep flag: see
:func:`is_sweep_argv` and :func:`dispatch`.) Every (algo, seed) is one trial: one
``train.py`` run, in a fresh Python process, into ``DIR/SWEEP/runs/<algo>_seed<k>/``.
The trials run as Ray tasks (``--backend ray``: ``ray.init(address=...)``, or a local
Ray instance of ``--num-cpus`` CPUs) or in a ``ProcessPoolExecutor`` (``--backend
local``); both run the same :func:`run_trial`, so for the same seeds they give the
same runs, bit for bit. ``DIR/SWEEP/``::

    runs/<algo>_seed<k>/   train.py's run directory, plus done.json once the trial succeeded
    logs/<algo>_seed<k>.log  the trial's output, every attempt appended
    failed/                the partial run directories of failed or interrupted attempts
    sweep_args.json        the training arguments shared by the trials (a re-run must match them)
    sweep.json, report.md, figures/
                           the aggregate: per algorithm and scenario, mean, 95 % CI and IQM
                           across training seeds; learning curves across seeds; the
                           classical baselines on the same evaluation seeds

``DIR/SWEEP/`` is an :class:`hyperloop_env.utils.outdir.OutputDir` of tool ``"sweep"``: its manifest
lists what the sweep wrote (sweep_args.json, logs, done.json files, the report), the report
is staged whole, one driver holds its lock at a time (a second fails at once, naming the
first), and a directory the sweep did not write is refused (``--overwrite``: one another
command wrote, replacing only what its manifest lists). Each run directory is train.py's own.

Faults: a trial that fails (non-zero exit, crash of its worker, ``--trial-timeout``)
is submitted again up to ``--max-retries`` times, then reported as failed in
sweep.json and report.md; the other trials go on. Re-running the same command skips
the trials whose run directory holds ``done.json``; interrupting the driver (Ctrl-C)
(or SIGTERM) stops the running trials, each with a checkpoint, and keeps the finished ones; the
pool's processes and their trainers die with the driver however it dies. A re-run continues
each partial run from its newest complete checkpoint (``train.py --resume``, bit for bit the
uninterrupted run) when it is the same run (algorithm, seed, hyperparameters); otherwise the
partial directory is moved to ``failed/`` and the trial starts from scratch.

Test hook: ``HYPERLOOP_SWEEP_FAIL="ppo:1,sac:0:1"`` (in the driver's environment)
makes the trial ppo/seed 1 fail on every attempt and sac/seed 0 on its first one,
in the trial's own process before training, so the retry path can be tested.

The modules:

* :mod:`agents.sweep.plan`: the argument types, the trials' shared ``train.py`` arguments,
  :class:`TrialSpec`.
* :mod:`agents.sweep.trial`: one attempt of a trial (:func:`run_trial`), resumed where it can be.
* :mod:`agents.sweep.process`: the trainers' processes (die with their parent, stop, SIGTERM).
* :mod:`agents.sweep.backends`: :class:`LocalBackend`, :class:`RayBackend`, the retry loop.
* :mod:`agents.sweep.aggregation`: :func:`aggregate` (``sweep.json``'s statistics).
* :mod:`agents.sweep.report`: the figures, ``report.md`` and :func:`write_report`.
* :mod:`agents.sweep.cli`: :func:`dispatch`, :func:`build_parser`, the driver and :func:`main`.

Their public names are re-exported here (``agents.sweep.main``, ``agents.sweep.run_trial``, ...:
the local and the Ray workers call ``agents.sweep.run_trial``); everything else is imported from
its own module.
"""

# re-exports: the public names agents.sweep had before the split
from .aggregation import CURVES, KEY_METRICS, REFERENCE, aggregate  # noqa: F401
from .backends import LocalBackend, RayBackend  # noqa: F401
from .cli import EXIT_INTERRUPTED, add_sweep_arguments, build_parser, dispatch, is_sweep_argv, main  # noqa: F401
from .plan import DONE, FAIL_ENV, CLIError, TrialError, TrialSpec, is_complete, trial_name  # noqa: F401
from .report import plot_final_metric, plot_learning_curves, write_report  # noqa: F401
from .trial import run_trial  # noqa: F401

__all__ = ["main", "build_parser", "dispatch", "is_sweep_argv", "TrialSpec", "TrialError", "run_trial",
           "aggregate", "write_report", "FAIL_ENV"]
