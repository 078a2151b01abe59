"""
The vehicles of the loop core: one update of one vehicle or of a fleet, and what it did.

:func:`step_or_zero` is one update of one vehicle, :func:`fleet_step_or_zero` of a fleet
on one soil (:class:`~terrain_soil.core.fleet.FleetModel`); a :class:`Lane` is one
vehicle of :class:`~terrain_soil.bridge.loop.LoopCore` (its model, inputs, topics) and a
:class:`LaneTick` what one update did for it and the messages it sends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import enum
from typing import Any

from terrain_soil.bridge.inputs import InputTracker
from terrain_soil.bridge.messages import (
    MessageTypes,
    vehicle_totals_msg,
    wheel_snapshot_msg,
    wheel_wrench_msg,
)
from terrain_soil.bridge.topics import TopicConfig
from terrain_soil.core.fleet import FleetModel
from terrain_soil.core.model import ModelError, TerrainModel
from terrain_soil.core.results import StepResult
from terrain_soil.core.vehicle import WheelStates

__all__ = [
    'Lane',
    'LaneTick',
    'TickStatus',
    'fleet_step_or_zero',
    'step_or_zero',
    'wheels_of_lane',
]


def step_or_zero(
    model: TerrainModel, tracker: InputTracker, now_s: float, dt_s: float, stale_timeout_s: float
) -> tuple[StepResult, bool, str | None]:
    """
    One update at ``now_s``: a model step with the tracker's inputs, or zero forces.

    The inputs are stale when the oldest of them is more than ``stale_timeout_s``
    away from ``now_s`` (either way) or one has not arrived; the step is at most
    ``stale_timeout_s`` long, so that a stalled caller does not make one huge step.

    Parameters
    ----------
    model : TerrainModel
        The model to step.
    tracker : InputTracker
        Newest inputs.
    now_s : float
        Clock time of the update [s].
    dt_s : float
        Time since the previous update [s].
    stale_timeout_s : float
        ``stale_input_timeout_s`` [s].

    Returns
    -------
    tuple
        (result, stale, error): ``stale`` is True when the inputs were stale or
        missing; ``error`` is the text of the error when the step failed (any
        exception: a ModelError as it is, others with their type), else None.
        Zero forces are returned then, and the model state is as before the step.

    """
    (result,), (stale,), error = _update(
        [tracker],
        lambda: [model.zero_result()],
        lambda dt, states: [model.step(dt, states[0])],
        now_s,
        dt_s,
        stale_timeout_s,
    )
    return result, stale, error


def fleet_step_or_zero(
    fleet: FleetModel,
    trackers: list[InputTracker],
    now_s: float,
    dt_s: float,
    stale_timeout_s: float,
) -> tuple[list[StepResult], list[bool], str | None]:
    """
    One update of a fleet: :func:`step_or_zero` for several vehicles on one soil.

    A vehicle with stale or missing inputs loads nothing and rests (zero forces) while
    the others step; when every vehicle's inputs are stale, nothing steps.

    Returns
    -------
    tuple
        (results, stale, error): one result and one stale flag per vehicle, in the
        fleet's order; ``error`` as for :func:`step_or_zero` (zero forces for all then).

    """
    names = fleet.names

    def step(dt: float, states: list[WheelStates | None]) -> list[StepResult]:
        results = fleet.step(dt, dict(zip(names, states)))
        return [results[n] for n in names]

    return _update(
        trackers,
        lambda: list(fleet.zero_results().values()),
        step,
        now_s,
        dt_s,
        stale_timeout_s,
    )


def _update(
    trackers: list[InputTracker],
    zero: Callable[[], list[StepResult]],
    step: Callable[[float, list[WheelStates | None]], list[StepResult]],
    now_s: float,
    dt_s: float,
    stale_timeout_s: float,
) -> tuple[list[StepResult], list[bool], str | None]:
    """
    One guarded update of one vehicle or a fleet: fresh states, the step, or zero forces.

    A vehicle's states are None when its inputs are stale or missing; nothing steps
    when all are. Any exception out of the states or the step gives ``zero()`` and its
    text (see :func:`step_or_zero`); the model state is then as before the step.
    """
    n = len(trackers)
    try:
        states = [
            t.wheel_states(now_s) if abs(t.input_age_s(now_s)) <= stale_timeout_s else None
            for t in trackers
        ]
    except Exception as err:  # noqa: B902 - no input may end the loop
        return zero(), [False] * n, f'wheel states failed: {type(err).__name__}: {err}'
    stale = [s is None for s in states]
    if all(stale):
        return zero(), stale, None
    # A step that raises leaves the model state as it was (TerrainModel.step, FleetModel.step).
    try:
        return step(min(dt_s, stale_timeout_s), states), stale, None
    except ModelError as err:
        return zero(), [False] * n, str(err)
    except Exception as err:  # noqa: B902 - no input may end the loop
        return zero(), [False] * n, f'model step failed: {type(err).__name__}: {err}'


@dataclass(frozen=True)
class Lane:
    """
    One vehicle of the loop: its model, input tracker, topics and wheel frames.

    Attributes
    ----------
    name : str
        The vehicle's name (``vehicles.names``); '' for the one unnamed vehicle.
    model : TerrainModel
        Its model (a fleet's vehicles share one grid).
    tracker : InputTracker
        Its inputs.
    topics : TopicConfig
        Its topics (:meth:`TopicConfig.for_vehicle`).
    wheel_frames : list of str
        Frames of its wheels' wrenches.
    offset : int
        Index of its first wheel among the wheels of all vehicles.

    """

    name: str
    model: TerrainModel
    tracker: InputTracker
    topics: TopicConfig
    wheel_frames: list[str]
    offset: int

    @property
    def wheel_names(self) -> list[str]:
        """Return its wheel (or track) names."""
        return self.model.wheel_names


class TickStatus(enum.Enum):
    """What one update of the loop did."""

    #: The model stepped with fresh inputs.
    STEPPED = 'stepped'
    #: Inputs stale or missing: zero forces at the current sinkage.
    STALE = 'stale'
    #: The model step failed: zero forces, the error in :attr:`Tick.error`.
    MODEL_ERROR = 'model_error'
    #: The clock jumped back (a simulator reset): inputs (and soil, unless kept) reset, nothing
    #: goes out.
    CLOCK_RESET = 'clock_reset'


@dataclass(frozen=True)
class LaneTick:
    """
    What one vehicle of the loop did on an update, and builds its messages.

    Attributes
    ----------
    name : str
        The vehicle (``''`` for the one unnamed vehicle).
    status : TickStatus
        STEPPED, STALE (its inputs), or MODEL_ERROR (the step of all failed).
    result : StepResult
        Its result (zero forces unless STEPPED).
    wrench_wheels : range
        Indices (among its own wheels) of the wheels whose wrench goes out.

    """

    name: str
    status: TickStatus
    result: StepResult
    wrench_wheels: range

    def snapshot_msg(self, types: MessageTypes) -> Any:
        """Build the all-wheel snapshot of this tick (model time, wheel table)."""
        result = self.result
        return wheel_snapshot_msg(types, result.time_s, result.wheel_names, result.wheel_table())

    def totals_msg(self, types: MessageTypes) -> Any:
        """Build the vehicle totals of this tick."""
        return vehicle_totals_msg(types, self.result.time_s, self.result.vehicle_row())

    def wrench_msgs(
        self, types: MessageTypes, frames: list[str], time_s: float
    ) -> list[tuple[int, Any]]:
        """``(wheel index, WrenchStamped)`` of the wheels due, stamped at ``time_s``."""
        table = self.result.wheel_table()
        return [
            (i, wheel_wrench_msg(types, table, i, time_s, frames[i]))
            for i in self.wrench_wheels
        ]


def wheels_of_lane(wheels: range, offset: int, n: int) -> range:
    """Return the part of a range over all vehicles' wheels that is one vehicle's, own indices."""
    every, start = wheels.step, wheels.start
    # The first of the range at or after the vehicle's first wheel.
    first = start if start >= offset else start + -((start - offset) // every) * every
    stop = min(wheels.stop, offset + n)
    return range(first - offset, max(first, stop) - offset, every)
