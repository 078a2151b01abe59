"""
Ready a process for steady steps: kernels loaded, start-up objects out of the collector's way.

Two things made single steps of a long drive stall (``benchmarks/long_drive.py``):

- Most of the step's numba kernels are compiled for the types of their first call and
  read from numba's cache then: 5-8 ms each, 20-35 ms in all, in a model's first step.
  :func:`warm_kernels` steps a scratch model of the same vehicle and grid twice, far
  from anything, when the first :class:`~terrain_soil.core.model.TerrainModel` of a
  process is built; the scratch model spills nothing and is dropped.
- Python's full (generation 2) garbage collection walks every tracked object: about
  120 000 after the imports (numpy, numba), 17-24 ms a collection here and 46 ms once
  under load, in whatever step it falls. :func:`freeze_start_up_objects` collects once
  and then moves the survivors to the collector's permanent generation
  (``gc.freeze()``), so later collections walk only what the run itself made (a
  collection then takes microseconds). The warm-up calls it; the node calls it again
  once its publishers and subscriptions exist.
"""

from __future__ import annotations

import gc
from typing import Any

import numpy as np

__all__ = ['freeze_start_up_objects', 'warm_kernels']

_warm = False


def freeze_start_up_objects() -> None:
    """Collect garbage once, then exempt every surviving object from later collections."""
    gc.collect()
    gc.freeze()


def warm_kernels(params: Any, model_type: Any) -> None:
    """
    Step a scratch ``model_type(params)`` twice, once per process (later calls return).

    The scratch model has no terrain-code map and keeps every tile in memory; a
    vehicle whose states cannot be built from its base pose (a failure here) is left
    to load its kernels in its first step, as before. Then the start-up objects are
    frozen (:func:`freeze_start_up_objects`).
    """
    global _warm
    if _warm:
        return
    _warm = True
    from terrain_soil.core.vehicle import wheel_states_from_vehicle

    try:
        scratch = model_type(
            params.replace({'soil.map_file': '', 'grid.resident_radius_m': 0.0})
        )
        p = scratch.params
        spin = np.full(len(p.wheel_names), 1.05 / scratch.rolling_radius_m)
        for step in range(2):
            states = wheel_states_from_vehicle(
                p, x_m=0.05 * step, y_m=0.0, yaw_rad=0.0, vx_m_s=1.0, vy_m_s=0.0,
                yaw_rate_rad_s=0.0, spin_rad_s=spin,
            )
            scratch.step(0.05, states)
        scratch.close()
        del scratch
    except Exception:  # noqa: B902 - an optimisation only: the real step reports its errors
        pass
    freeze_start_up_objects()
