"""Frequency response and robustness of any controller, classical or learned (``python -m hyperloop_env.analysis``).

* :mod:`~hyperloop_env.analysis.sweep`: stepped-sine excitation of the nonlinear pod, every frequency a pod of one
  vector env; the fundamental and the harmonic distortion fitted by least squares;
* :mod:`~hyperloop_env.analysis.linear`: the linearised pod closed with a controller's ``discrete_realisation()``
  (python-control), the same transmissibility exactly, and the gain, phase and disk margins;
* :mod:`~hyperloop_env.analysis.frequency`: both for a set of controllers (the rows of transmissibility.csv);
* :mod:`~hyperloop_env.analysis.robustness`: Wk r.m.s. against each model parameter's error;
* :mod:`~hyperloop_env.analysis.figures` draws them, :mod:`~hyperloop_env.analysis.report` writes them, and
  :func:`~hyperloop_env.analysis.report.write_analysis` is what the benchmark's ``--analysis`` calls.

Controllers and models are found through :mod:`hyperloop_env.plugins`, as the benchmark finds them. See
docs/analysis.md.
"""

from hyperloop_env.analysis.report import AnalysisReport, write_analysis

__all__ = ["write_analysis", "AnalysisReport"]
