"""Train SAC, PPO or TD3 on a hyperloop_env task, checkpoint, resume, and benchmark the result.

``python train.py`` (see :func:`build_parser` for the flags) trains the default
SAC agent on ``hyperloop_env/HyperloopPod-v1`` and writes ``runs/<name>/``::

    model.zip            the trained agent (SB3 zip)
    vecnormalize.pkl     observation / reward normalisation statistics (if normalize)
    config.yml           the resolved hyperparameters, keyed by env id (usable as --config)
    run.json             algo, env id, seed, versions, command line, final step count
    checkpoints/         every checkpoint_freq steps and at the end: rl_model_<N>_steps.zip,
                         rl_model_vecnormalize_<N>_steps.pkl, rl_model_replay_buffer_<N>_steps.pkl
                         (the latest only), rl_model_trainer_<N>_steps.pkl (envs and random state),
                         rl_model_<N>_steps.complete (written last), state.json (the latest one)
    tb/                  TensorBoard logs (eval/wk_rms_m_s2 from the in-training evaluation)
    evaluations.csv      the in-training evaluations (steps, Wk RMS, contacts, mean reward)
    metrics.json, metrics.csv, report.md, figures/
                         the final benchmark: the agent beside passive, lead, lead_pd,
                         skyhook and lqr on held-out seeds (>= 1_000_000; training seeds
                         stay below; the report says whether the seeds used are disjoint)

The LQR is a full-state controller: it is evaluated on a copy of the agent's env
config with ``observe="state"`` (same tracks and seeds; the evaluator builds each
policy's env in its own observation mode), so with the default sensor
observations it is an oracle with information the agent does not have.

The agent is evaluated through :class:`agents.policy.TrainedPolicy`, which applies
the saved VecNormalize statistics and the frame stack to raw observations, so the
shared evaluator calls it like any classical controller (and
:class:`agents.residual.ResidualPolicy` on top for a residual agent).

Ctrl-C (SIGINT) or SIGTERM during training stops at the end of the current iteration,
saves a checkpoint and exits with status 130; ``--resume runs/<name>`` continues from the
newest complete checkpoint exactly as the uninterrupted run would have (the training envs
mid-episode, the random generators, the replay buffer, the step count, the TensorBoard run
and the evaluation seeds carried on), or says what it lost. A checkpoint is whole or
absent: what a killed write leaves is removed at the next start (:mod:`agents.train.checkpoints`).

The run directory goes through :class:`hyperloop_env.utils.outdir.OutputDir` (tool ``"train"``):
a new run writes a new directory, every file it writes is listed in the directory's
manifest, and a second writer fails at once, naming the first. Every value of the command
line and the config is checked before the directory is created (:mod:`agents.train.prepare`).

The modules:

* :mod:`agents.train.cli`: the command line (:func:`build_parser`, :func:`main`).
* :mod:`agents.train.envs`: the env id and the training VecEnv (:func:`make_train_env`).
* :mod:`agents.train.training`: the callbacks and the training run.
* :mod:`agents.train.prepare`: a new run's settings, checked (probe env, model) before anything is created.
* :mod:`agents.train.rundir`: the run directory (an ``OutputDir``), ``run.json``, ``config.yml``.
* :mod:`agents.train.checkpoints`: checkpoints that are whole or absent, and the exact resume.
* :mod:`agents.train.evaluation`: the final benchmark and ``--eval-only``.
* :mod:`agents.train.common`: the defaults and :class:`CLIError`.

The public names ``agents.train`` had before the split are re-exported here (``agents.train.main``,
``agents.train.build_parser``, ...); everything else is imported from its own module.
"""

# re-exports: the public names agents.train had before the split
from .checkpoints import Checkpoint, clean_up, save_checkpoint, scan  # noqa: F401
from .cli import build_parser, main  # noqa: F401
from .common import BASELINES, CHECKPOINT_PREFIX, DEFAULT_ENV, EXIT_INTERRUPTED, CLIError  # noqa: F401
from .envs import (  # noqa: F401
    OVERRIDE_FLAGS, cli_overrides, complete_env_kwargs, env_short_name, make_train_env, parse_env_kwargs,
    resolve_env_id)
from .evaluation import run_final_benchmark  # noqa: F401
from .prepare import RunSettings, build_model, check_run, probe_model, resolve_new_run  # noqa: F401
from .rundir import find_checkpoint, next_run_dir, open_new_run, open_run, seed_facts  # noqa: F401
from .training import live_policy  # noqa: F401

__all__ = ["main", "build_parser", "resolve_env_id", "make_train_env", "live_policy", "CLIError"]
