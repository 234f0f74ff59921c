"""Reproduce the paper's passive and controlled results as a report: numbers, figures, a README.

Usage::

    python -m hyperloop_env.reproduce --out reproduction

writes ``reproduction/paper.json`` (every reproduced number), PNG figures and
``reproduction/README.md`` (a table putting each reproduced number beside the
paper's). The directory is built under a temporary name next to ``--out`` and
renamed into place at the end, so a report is written whole or not at all; an
existing report at ``--out`` is replaced.

Layout: compute, then plot (python-control's ``*_response`` / ``*_plot`` split).
Each :class:`Section` holds

* ``compute(config) -> dict``: the data (SI units in the key names), no plotting;
* ``summary(data) -> dict``: the entries it adds to ``paper.json``;
* ``rows(data) -> list[Row]``: its lines of the README table;
* ``figures``: :class:`FigureSpec` s whose ``plot(data, fig)`` draws on a fresh
  matplotlib :class:`~matplotlib.figure.Figure` and computes nothing.

To add results, write those four pieces and append a :class:`Section` to
:data:`SECTIONS` (or pass a list to :func:`build_report`).

The controlled results (:data:`CONTROLLED_SECTIONS`, paper Fig. 14-21) use the
paper's setting: ideal actuators, exact state observations, the lead of eq. 20 on
the primary displacement z_p (eq. 18) and the PD of Table 4 on z_s, as
:mod:`baselines.controllers` runs them (Tustin, 200 Hz). Fig. 14-16 come from the
discrete closed loop of the linear corner (:func:`sampled_closed_loop`,
:func:`closed_loop_track_response`), with the continuous loop drawn alongside;
Fig. 17-21 are episodes of the gymnasium envs (:func:`run_env_episode`).
The controllers are asked for by name through :mod:`hyperloop_env.plugins` and the
linear plant comes from :mod:`hyperloop_env.model.compensators`, so this package never imports
``baselines`` or ``agents``.

Modules, along the paper's sections:

==================  ==========================================================================
``base``            :class:`ReproConfig`, :class:`Row`, :class:`FigureSpec`, :class:`Section`,
                    :data:`PAPER`, shared helpers, :func:`simulate_quarter`, :func:`simulate_pod`
``levitation``      section 2.1: lift and drag, the linearised lift (Fig. 2-4)
``passive``         sections 2.2-2.3: passive poles, zeros, damping; step responses (Fig. 6)
``uncertainty``     ±20 % on m_p, m_s, Λ_L: passive (Fig. 7) and controlled (Fig. 15)
``loops``           the controlled setting: env, controllers, sampled and continuous closed loops
``controlled``      section 3.2: controlled steps (Fig. 14), acceleration PSD vs UTACV (Fig. 16)
``quarter``         section 4, quarter: 5 mm bump (Fig. 17, 19), white noise (Fig. 18)
``pod``             section 4, 3-DOF pod: bump (Fig. 20), combined sines (Fig. 21)
``sections``        :data:`SECTIONS` and :data:`CONTROLLED_SECTIONS`, in order
``writer``          :func:`build_report`, :func:`write_report`: paper.json, figures, README.md
``cli``             :func:`main` (``python -m hyperloop_env.reproduce``)
==================  ==========================================================================

Paper references are the paper's figure, table and equation numbers;
``docs/reference.md`` §2 holds the independently checked values.
"""

from __future__ import annotations

from hyperloop_env.reproduce.base import (
    PAPER,
    FigureSpec,
    ReproConfig,
    Row,
    Section,
    simulate_pod,
    simulate_quarter,
)
from hyperloop_env.reproduce.cli import main
from hyperloop_env.reproduce.controlled import compute_controlled_psd, compute_controlled_steps
from hyperloop_env.reproduce.levitation import compute_levitation
from hyperloop_env.reproduce.loops import (
    CONTROLLED,
    closed_loop_track_response,
    continuous_closed_loop,
    control_actuators,
    make_paper_controller,
    make_paper_env,
    run_env_episode,
    sampled_closed_loop,
)
from hyperloop_env.reproduce.passive import compute_passive_linear, compute_step_responses
from hyperloop_env.reproduce.pod import (
    compute_controlled_combined_sines,
    compute_controlled_pod_bump,
    compute_pod_bump,
)
from hyperloop_env.reproduce.quarter import (
    compute_controlled_quarter_bump,
    compute_controlled_white_noise,
    compute_quarter_bump,
)
from hyperloop_env.reproduce.sections import CONTROLLED_SECTIONS, SECTIONS
from hyperloop_env.reproduce.uncertainty import compute_controlled_uncertainty, compute_uncertainty
from hyperloop_env.reproduce.writer import Report, build_report, write_report

__all__ = [
    "ReproConfig",
    "Row",
    "FigureSpec",
    "Section",
    "SECTIONS",
    "PAPER",
    "simulate_quarter",
    "simulate_pod",
    "compute_levitation",
    "compute_passive_linear",
    "compute_step_responses",
    "compute_uncertainty",
    "compute_quarter_bump",
    "compute_pod_bump",
    "CONTROLLED",
    "CONTROLLED_SECTIONS",
    "control_actuators",
    "make_paper_env",
    "make_paper_controller",
    "sampled_closed_loop",
    "closed_loop_track_response",
    "continuous_closed_loop",
    "run_env_episode",
    "compute_controlled_steps",
    "compute_controlled_uncertainty",
    "compute_controlled_psd",
    "compute_controlled_quarter_bump",
    "compute_controlled_white_noise",
    "compute_controlled_pod_bump",
    "compute_controlled_combined_sines",
    "build_report",
    "write_report",
    "main",
    "Report",
]
