"""The update decision shared by the node and the bag tool: step or zero, output schedule."""

from __future__ import annotations

import numpy as np

from terrain_soil.bridge.inputs import InputTracker
from terrain_soil.core.model import ModelError, StepResult, TerrainModel

__all__ = ["output_divider", "step_or_zero", "wrench_wheels"]


def output_divider(update_rate_hz: float, rate_hz: float) -> int:
    """Publish an output every n-th update so that its rate is close to ``rate_hz`` [-]."""
    return max(1, int(round(update_rate_hz / rate_hz)))


def wrench_wheels(tick: int, n_wheels: int, every: int) -> range:
    """
    The wheels whose wrench goes out on update ``tick`` (0 for the first).

    Each wheel's wrench goes out every ``every``-th update, wheel i on the updates
    with ``(tick - i) % every == 0``: staggered, so that a fast loop publishes a
    few wrenches per update instead of all of them on one update in ``every``.
    """
    return range(tick % every, n_wheels, every)


def step_or_zero(model: TerrainModel, tracker: InputTracker, now_s: float, dt_s: float,
                 stale_timeout_s: float) -> tuple[StepResult, bool, str | None]:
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
        missing; ``error`` is the ModelError text when the step failed (zero forces
        are returned then), else None.
    """
    states = None
    if abs(tracker.input_age_s(now_s)) <= stale_timeout_s:
        states = tracker.wheel_states(now_s)
    if states is None:
        return model.zero_result(), True, None
    try:
        result = model.step(min(dt_s, stale_timeout_s), states)
        if not (np.all(np.isfinite(result.wheel_table())) and np.all(np.isfinite(result.vehicle_row()))):
            raise ModelError("the step gave a non-finite output")
    except ModelError as err:
        return model.zero_result(), False, str(err)
    return result, False, None
