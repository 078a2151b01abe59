"""
Parameter sweeps and calibration of the terrain model, on Ray (floor 6).

:mod:`~terrain_soil.sweep.spec` reads a sweep spec, :mod:`~terrain_soil.sweep.runner`
runs one case exactly as ``terrain-soil-eval`` does and starts Ray,
:mod:`~terrain_soil.sweep.engine` fans the cases out (through
:mod:`~terrain_soil.sweep.executor`, which the paper's sweeps use too) and streams the
results, and
:mod:`~terrain_soil.sweep.cli` is ``terrain-soil-sweep``; the calibration
(``terrain-soil-calibrate``) runs its evaluations through the same runner. Ray, pyarrow
and SciPy (the ``sweep`` extra) are imported only here.
"""
