"""The hardware study: which actuator and damper make the pod comfortable, at what power.

``python -m baselines.hardware_study --out DIR``.

A grid over the primary actuator's force limit and bandwidth, the semi-active damper's bandwidth
and force range, and the speed (:mod:`.grid`); at each point the benchmark's references re-designed
(and ``lqg`` re-tuned) for that hardware, the best passive secondary for the speed and the
clairvoyant bound (:mod:`baselines.clairvoyant`), evaluated on held-out seeds with the shared
evaluator (:mod:`.study`); ``points.csv``, figures (:mod:`.figures`) and the answer in words with the
transfer path that limits it (:mod:`.answer`). See ``docs/hardware_study.md``.
"""

from .grid import NOMINAL, HardwarePoint, default_grid, quick_grid
from .study import ALL_CONTROLLERS, StudyConfig, collect_rows, run_unit, units_of

__all__ = ["HardwarePoint", "NOMINAL", "quick_grid", "default_grid", "StudyConfig", "ALL_CONTROLLERS", "run_unit",
           "units_of", "collect_rows"]
