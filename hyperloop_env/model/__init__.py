"""The pod's model: parameters, the equations of motion and their compiled kernels, the track, linear models.

Pure numerical code on arrays: nothing in this package imports gymnasium, a controller or a
training library. Modules, lowest first: :mod:`.params` (frozen dataclasses),
:mod:`.kernel_row` (the kernels' parameter row, the force laws), :mod:`.linear`
(python-control LTI models), :mod:`.track` (guideway profiles), :mod:`.physics` (the compiled
right-hand sides and batch steppers), :mod:`.stepping` (their Python entry points),
:mod:`.compensators` (the paper's lead and PD, the sampled corner).
"""
