"""
The paper's speed, moisture, radius and friction-angle sweeps, as tasks of the sweep executor.

:func:`run_sweeps` sends each sweep of Section 4 through
:func:`terrain_soil.sweep.executor.run_tasks`, the executor of
``terrain-soil-sweep``, as one task per axis value: the single element at each
speed of ``SPEEDS_M_S`` and each saturation of ``SATURATIONS_PCT``
(:func:`element_task`), the turning tire at each speed of ``SPEEDS_M_S`` over
the radii and the one speed of Fig. 11 over the sinkages (:func:`lateral_task`),
and the longitudinal bulldozing power at each speed and each friction angle
(:func:`longitudinal_task`). The tasks run in this process by default or as Ray
tasks; either way each is the same module-level function of plain values
(parameters as a flat ``name -> value`` mapping, lists of floats) returning plain
values (dicts of NumPy arrays), so the results are identical to the last digit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.params import TerrainParams
from terrain_soil.paper.bulldozing import (
    lateral_sweep,
    LateralSweep,
    longitudinal_bulldozing_power_w,
)
from terrain_soil.paper.element import element_history, ElementHistory, ElementLoading
from terrain_soil.paper.settings import (
    FRICTION_ANGLES_DEG,
    LATERAL_SINKAGE_M,
    RUT_DEPTHS_M,
    SATURATION_SPEED_M_S,
    SATURATIONS_PCT,
    SENSITIVITY_SPEED_M_S,
    SINKAGE_SWEEP_RADIUS_M,
    SINKAGE_SWEEP_SPEED_M_S,
    SPEEDS_M_S,
    TURN_RADII_M,
)
from terrain_soil.sweep.executor import run_tasks, TaskFailure

__all__ = [
    'Execution',
    'PaperSweeps',
    'element_task',
    'history_of',
    'lateral_of',
    'lateral_task',
    'longitudinal_task',
    'run_checked',
    'run_sweeps',
    'speed_sweep_tasks',
]


@dataclass(frozen=True)
class Execution:
    """
    Where the tasks of a sweep run: in this process, or on Ray.

    Attributes
    ----------
    serial : bool, default True
        Run the tasks one after another in this process, without Ray.
    address : str, optional
        Ray cluster address; a local Ray session on 127.0.0.1 when None.
    workers : int, optional
        Parallel tasks of a local Ray session; all cores when None.

    """

    serial: bool = True
    address: str | None = None
    workers: int | None = None


@dataclass(frozen=True)
class PaperSweeps:
    """
    Results of the paper's sweeps, as :class:`~terrain_soil.paper.table.PaperResults` has them.

    Attributes
    ----------
    speed_histories : dict
        Element history per speed [m/s] (Figs. 5-7).
    saturation_histories : dict
        Element history per degree of saturation [%] at 1.5 m/s (Fig. 8).
    lateral : LateralSweep
        Figs. 9, 10 and 12.
    sinkage : LateralSweep
        Fig. 11.
    longitudinal_power_w : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per speed [m/s] (Fig. 13) [W].
    friction_power_w : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per friction angle [deg] (Fig. 14) [W].

    """

    speed_histories: dict[float, ElementHistory]
    saturation_histories: dict[float, ElementHistory]
    lateral: LateralSweep
    sinkage: LateralSweep
    longitudinal_power_w: dict[float, NDArray]
    friction_power_w: dict[float, NDArray]


# --- the tasks: module-level functions of plain values ----------------------------------
def element_task(
    params: Mapping[str, Any], speed_m_s: float, saturation_pct: float | None = None
) -> dict[str, Any]:
    """
    Integrate the paper's soil element as the Stryker passes at one speed (one task).

    Parameters
    ----------
    params : Mapping
        Flat ``name -> value`` schema mapping (:attr:`TerrainParams.values`).
    speed_m_s : float
        Travel speed [m/s].
    saturation_pct : float, optional
        Degree of saturation replacing the parameters' ``soil.saturation_pct`` [%].

    Returns
    -------
    dict
        The :class:`~terrain_soil.paper.element.ElementHistory` as plain values
        (:func:`dataclasses.asdict`); :func:`history_of` turns it back.

    """
    p = TerrainParams.from_mapping(params)
    if saturation_pct is not None:
        p = p.replace({'soil.saturation_pct': saturation_pct})
    return dataclasses.asdict(element_history(p, speed_m_s))


def lateral_task(
    params: Mapping[str, Any],
    speed_m_s: float,
    turn_radii_m: Sequence[float],
    sinkage_m: float | Sequence[float],
) -> dict[str, Any]:
    """
    Compute one tire turning at one speed over a range of radii (one task).

    Parameters
    ----------
    params : Mapping
        Flat ``name -> value`` schema mapping (:attr:`TerrainParams.values`).
    speed_m_s : float
        Travel speed [m/s].
    turn_radii_m : sequence of float
        Turning radii [m].
    sinkage_m : float or sequence of float
        Tire sinkage, one or one per radius [m].

    Returns
    -------
    dict
        The :class:`~terrain_soil.paper.bulldozing.LateralSweep` of the one speed
        as plain values; :func:`lateral_of` joins the speeds.

    """
    sweep = lateral_sweep(
        TerrainParams.from_mapping(params),
        [speed_m_s],
        np.asarray(turn_radii_m, dtype=float),
        np.asarray(sinkage_m, dtype=float),
    )
    return dataclasses.asdict(sweep)


def longitudinal_task(
    params: Mapping[str, Any],
    rut_depths_m: Sequence[float],
    speed_m_s: float,
    friction_angle_deg: float | None = None,
) -> NDArray[np.float64]:
    """
    Compute the longitudinal bulldozing power of one tire over rut depths (one task).

    Parameters
    ----------
    params : Mapping
        Flat ``name -> value`` schema mapping (:attr:`TerrainParams.values`).
    rut_depths_m : sequence of float
        Rut depths (sinkages) [m].
    speed_m_s : float
        Travel speed [m/s].
    friction_angle_deg : float, optional
        Friction angle replacing the soil's, cohesion unchanged [deg].

    Returns
    -------
    numpy.ndarray
        Power at each rut depth [W].

    """
    return longitudinal_bulldozing_power_w(
        TerrainParams.from_mapping(params),
        np.asarray(rut_depths_m, dtype=float),
        speed_m_s,
        friction_angle_deg=friction_angle_deg,
    )


# --- plain results back into the scenario types ----------------------------------------
def history_of(plain: Mapping[str, Any]) -> ElementHistory:
    """
    Return the element history an :func:`element_task` returned as plain values.

    Parameters
    ----------
    plain : Mapping
        Result of :func:`element_task`.

    Returns
    -------
    ElementHistory

    """
    return ElementHistory(**{**plain, 'loading': ElementLoading(**plain['loading'])})


def lateral_of(plains: Sequence[Mapping[str, Any]]) -> LateralSweep:
    """
    Join the one-speed results of :func:`lateral_task` into one sweep over the speeds.

    Parameters
    ----------
    plains : sequence of Mapping
        Results of :func:`lateral_task` at the same radii and sinkages, in speed order.

    Returns
    -------
    LateralSweep
        The speed-indexed fields stacked, shape (speeds, radii); the others of the first.

    """
    stacked = ('speed_m_s', 'demand_n', 'displacement_m', 'power_w')
    return LateralSweep(
        **{
            name: np.concatenate([p[name] for p in plains]) if name in stacked else value
            for name, value in plains[0].items()
        }
    )


# --- running them -----------------------------------------------------------------------
def run_checked(
    function: Callable[..., Any],
    tasks: Sequence[Mapping[str, Any]],
    execution: Execution | None = None,
) -> list[Any]:
    """
    Run tasks through :func:`~terrain_soil.sweep.executor.run_tasks`; raise what a task raised.

    Parameters
    ----------
    function : callable
        Module-level function, called as ``function(**task)``.
    tasks : sequence of Mapping
        Keyword arguments of each call.
    execution : Execution, optional
        In this process (the default, None) or on Ray.

    Returns
    -------
    list
        The results, in task order.

    Raises
    ------
    Exception
        The error of the first task that failed (on Ray, also an instance of the
        task's exception class).
    SweepError
        When Ray is not installed or cannot start.

    """
    execution = Execution() if execution is None else execution
    results = run_tasks(
        function,
        tasks,
        serial=execution.serial,
        address=execution.address,
        workers=execution.workers,
    )
    for result in results:
        if isinstance(result, TaskFailure):
            raise result.error
    return results


def speed_sweep_tasks(params: TerrainParams) -> list[dict[str, Any]]:
    """
    Return the tasks of the element's speed sweep (Figs. 5-7), one per ``SPEEDS_M_S``.

    Parameters
    ----------
    params : TerrainParams
        Parameters of the paper's run.

    Returns
    -------
    list of dict
        Keyword arguments of :func:`element_task`.

    """
    return [{'params': dict(params.values), 'speed_m_s': v} for v in SPEEDS_M_S]


def run_sweeps(
    params: TerrainParams,
    execution: Execution | None = None,
    *,
    progress: Callable[[str], None] = lambda _msg: None,
) -> PaperSweeps:
    """
    Run the paper's speed, moisture, radius and friction-angle sweeps through the executor.

    Parameters
    ----------
    params : TerrainParams
        Parameters of the paper's run.
    execution : Execution, optional
        In this process (the default, None) or on Ray.
    progress : callable, optional
        Called with a one-line message as each group of sweeps finishes.

    Returns
    -------
    PaperSweeps

    Raises
    ------
    SweepError
        When Ray is not installed or cannot start.

    """
    values = dict(params.values)
    saturation_tasks = [
        {'params': values, 'speed_m_s': SATURATION_SPEED_M_S, 'saturation_pct': s}
        for s in SATURATIONS_PCT
    ]
    speed_tasks = speed_sweep_tasks(params)
    histories = [
        history_of(h) for h in run_checked(element_task, speed_tasks + saturation_tasks, execution)
    ]
    progress('single element at 1.5, 3 and 6 m/s (Figs. 5-7)')
    progress('single element at S = 30, 50, 70 % (Fig. 8)')
    radii = [float(r) for r in TURN_RADII_M]
    depths = [float(z) for z in RUT_DEPTHS_M]
    lateral = run_checked(
        lateral_task,
        [
            *(
                {
                    'params': values,
                    'speed_m_s': v,
                    'turn_radii_m': radii,
                    'sinkage_m': LATERAL_SINKAGE_M,
                }
                for v in SPEEDS_M_S
            ),
            {
                'params': values,
                'speed_m_s': SINKAGE_SWEEP_SPEED_M_S,
                'turn_radii_m': [float(SINKAGE_SWEEP_RADIUS_M)] * len(depths),
                'sinkage_m': depths,
            },
        ],
        execution,
    )
    progress('lateral bulldozing (Figs. 9-12)')
    power = run_checked(
        longitudinal_task,
        [
            *({'params': values, 'rut_depths_m': depths, 'speed_m_s': v} for v in SPEEDS_M_S),
            *(
                {
                    'params': values,
                    'rut_depths_m': depths,
                    'speed_m_s': SENSITIVITY_SPEED_M_S,
                    'friction_angle_deg': phi,
                }
                for phi in FRICTION_ANGLES_DEG
            ),
        ],
        execution,
    )
    progress('longitudinal bulldozing (Figs. 13-14)')
    n = len(SPEEDS_M_S)
    return PaperSweeps(
        speed_histories=dict(zip(SPEEDS_M_S, histories[:n], strict=True)),
        saturation_histories=dict(zip(SATURATIONS_PCT, histories[n:], strict=True)),
        lateral=lateral_of(lateral[:n]),
        sinkage=lateral_of(lateral[n:]),
        longitudinal_power_w=dict(zip(SPEEDS_M_S, power[:n], strict=True)),
        friction_power_w=dict(zip(FRICTION_ANGLES_DEG, power[n:], strict=True)),
    )
