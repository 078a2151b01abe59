"""
The loop core: one update loop for the node (timer ticks) and the evaluator (bag time).

:class:`LoopCore` owns the terrain model, the input tracker and the output
schedule. Its callers hand it input messages as they arrive and call
:meth:`LoopCore.tick` with the clock time of each update; the returned
:class:`Tick` says what happened (a step, zero forces on stale input, a model
error, a clock reset) and what goes out on this tick: the snapshot and totals
always, the wrenches of a few wheels (staggered), and a soil map when the
chunked map job finishes. The node publishes a tick's messages, the evaluator
writes them into a bag; neither decides anything of its own, so live and
offline results cannot drift apart.
"""

from __future__ import annotations

import collections
from collections.abc import Mapping
from dataclasses import dataclass
import statistics
import time
from typing import Any

from terrain_soil.bridge.inputs import InputStatus, InputTracker, Rejection
from terrain_soil.bridge.lanes import (
    fleet_step_or_zero,
    Lane,
    LaneTick,
    step_or_zero,
    TickStatus,
    wheels_of_lane,
)
from terrain_soil.bridge.messages import MessageTypes
from terrain_soil.bridge.soil_map import SoilMapJob
from terrain_soil.bridge.topics import TopicConfig
from terrain_soil.core.fleet import FleetModel
from terrain_soil.core.fleet_params import fleet_vehicles
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.core.results import StepResult

__all__ = [
    'CLOCK_RESET_POLICIES',
    'Lane',
    'LaneTick',
    'MAP_TILES_PER_TICK',
    'RATE_MIN_TICKS',
    'RATE_TOLERANCE',
    'RATE_WINDOW_TICKS',
    'LoopCore',
    'Tick',
    'TickStatus',
    'output_divider',
    'fleet_step_or_zero',
    'step_or_zero',
    'wrench_wheels',
]

#: Tiles of the soil map read per tick (0.05-0.15 ms each), so that a map never stalls a tick.
MAP_TILES_PER_TICK = 4
#: What a clock that jumps back does: 'reset' the soil and energies, or 'keep' them.
CLOCK_RESET_POLICIES = ('reset', 'keep')
#: Recent tick intervals whose median gives :attr:`LoopCore.observed_rate_hz`.
RATE_WINDOW_TICKS = 32
#: Tick intervals measured before :attr:`LoopCore.observed_rate_hz` is given.
RATE_MIN_TICKS = 5
#: The output schedule follows the observed tick rate once it is this far off [-].
RATE_TOLERANCE = 0.2


def output_divider(update_rate_hz: float, rate_hz: float) -> int:
    """Publish an output every n-th update so that its rate is close to ``rate_hz`` [-]."""
    return max(1, int(round(update_rate_hz / rate_hz)))


def wrench_wheels(tick: int, n_wheels: int, every: int) -> range:
    """
    Return the wheels whose wrench goes out on update ``tick`` (0 for the first).

    Each wheel's wrench goes out every ``every``-th update, wheel i on the updates
    with ``(tick - i) % every == 0``: staggered, so that a fast loop publishes a
    few wrenches per update instead of all of them on one update in ``every``.
    """
    return range(tick % every, n_wheels, every)


@dataclass(frozen=True)
class Tick:
    """
    One update of the loop and what goes out on it.

    Attributes
    ----------
    index : int
        Number of the update among those that publish (0 for the first); a clock
        reset takes no number.
    time_ns : int
        Clock time of the update [ns].
    dt_s : float
        Time since the previous update (one period for the first) [s].
    status : TickStatus
        What the update did.
    result : StepResult or None
        The step's result (zero forces unless STEPPED); None on a clock reset.
    error : str or None
        The model error of a MODEL_ERROR tick.
    wrench_wheels : range
        Indices of the wheels whose wrench goes out on this tick.
    soil_map : object or None
        A finished soil-map PointCloud2 (of the core's message types), or None.
    notice : str or None
        A queued parameter change that could not be applied on this tick.
    step_wall_s : float or None
        Wall time of the model step, None when the model did not step [s].
    lanes : tuple of LaneTick
        Each vehicle's part, in vehicle order (one for the one unnamed vehicle; none on
        a clock reset). ``result`` and ``wrench_wheels`` are the first vehicle's.

    """

    index: int
    time_ns: int
    dt_s: float
    status: TickStatus
    result: StepResult | None
    error: str | None
    wrench_wheels: range
    soil_map: Any
    notice: str | None = None
    step_wall_s: float | None = None
    lanes: tuple[LaneTick, ...] = ()

    @property
    def time_s(self) -> float:
        """Clock time of the update [s]."""
        return self.time_ns * 1e-9

    @property
    def publishes(self) -> bool:
        """Tell whether this tick sends anything (False for a clock reset, which sends nothing)."""
        return self.result is not None

    def snapshot_msg(self, types: MessageTypes) -> Any:
        """Build the all-wheel snapshot of the first vehicle (model time, wheel table)."""
        return self.lanes[0].snapshot_msg(types)


class LoopCore:
    """
    The model, the input tracker and the output schedule, driven by clock ticks.

    Parameters
    ----------
    params : TerrainParams
        Vehicle, soil, grid and rates.
    topics : TopicConfig
        Frames of the soil map and wrenches.
    types : MessageTypes
        Message classes the soil map is built from (rclpy's or a typestore's).
    rate_hz : float, optional
        Update rate that the output dividers are set for, fixed (the evaluator,
        which ticks at exactly this rate); when omitted, ``update_rate_hz`` of
        the parameters (and its live changes), and the dividers follow the tick
        rate observed when the clock does not tick as configured (a sim-time
        /clock slower than ``update_rate_hz``) [Hz].
    map_tiles_per_tick : int, default MAP_TILES_PER_TICK
        Soil-map tiles read per tick.
    on_clock_reset : {'reset', 'keep'}, default 'reset'
        When input stamps or the clock jump back (a simulator reset): 'reset'
        the soil, energies and model time; 'keep' them, and take the jump as a
        new time origin of the inputs only.

    With ``vehicles.names`` in the parameters (:mod:`terrain_soil.core.fleet_params`)
    the loop steps a :class:`~terrain_soil.core.fleet.FleetModel`: one :class:`Lane`
    per vehicle, each with its own inputs, topics and outputs, all on one soil.

    Raises
    ------
    ParamError
        For ``vehicles.*`` values that name no valid fleet (one line).

    """

    def __init__(
        self,
        params: TerrainParams,
        topics: TopicConfig,
        types: MessageTypes,
        *,
        rate_hz: float | None = None,
        map_tiles_per_tick: int = MAP_TILES_PER_TICK,
        on_clock_reset: str = 'reset',
    ) -> None:
        if on_clock_reset not in CLOCK_RESET_POLICIES:
            raise ValueError(f"on_clock_reset must be 'reset' or 'keep', got {on_clock_reset!r}")
        self.on_clock_reset = on_clock_reset
        vehicles = fleet_vehicles(params)
        if vehicles is None:
            self._fleet = None
            self._soil = self._model = TerrainModel(params)
            models = {'': self._model}
        else:
            self._fleet = self._soil = FleetModel(vehicles, soil=params)
            models = self._fleet.models
            self._model = next(iter(models.values()))
        self.lanes: list[Lane] = []
        offset = 0
        for name, model in models.items():
            own = topics.for_vehicle(name)
            frames = [own.wheel_frame_of(w) for w in model.wheel_names]
            self.lanes.append(Lane(name, model, InputTracker(model.params), own, frames, offset))
            offset += len(frames)
        self._trackers = [lane.tracker for lane in self.lanes]
        self._tracker = self._trackers[0]
        self._by_name = {lane.name: lane.tracker for lane in self.lanes}
        self._topics = topics
        self._types = types
        self._fixed_rate_hz = rate_hz
        self._map_tiles = map_tiles_per_tick
        self._pending: dict[str, Any] = {}
        self._index = 0
        self._last_ns: int | None = None
        self._map_job: SoilMapJob | None = None
        self._tick_dts_s: collections.deque[float] = collections.deque(maxlen=RATE_WINDOW_TICKS)
        self._observed_rate_hz: float | None = None
        #: Simulator resets seen on the inputs (stamps that jumped back).
        self.input_resets = 0
        #: (clock time of the tick before, topic, old stamp, new stamp) of each input reset.
        self.input_reset_log: list[tuple[int | None, str, float, float]] = []
        #: Jumps back of the clock that drives the ticks.
        self.clock_resets = 0
        self._n_wheels = offset
        self._configure()

    # --- state -----------------------------------------------------------------------------
    @property
    def model(self) -> TerrainModel:
        """Return the terrain model: of the one vehicle, or of a fleet's first (one grid)."""
        return self._model

    @property
    def soil_model(self) -> TerrainModel | FleetModel:
        """Return what steps the soil: the model, or the fleet (reset, idle, save, load)."""
        return self._soil

    @property
    def fleet(self) -> FleetModel | None:
        """Return the fleet, or None for the one unnamed vehicle."""
        return self._fleet

    @property
    def tracker(self) -> InputTracker:
        """Return the input tracker: of the one vehicle, or of a fleet's first (see lanes)."""
        return self._tracker

    @property
    def vehicle_names(self) -> list[str]:
        """Return the vehicle names (``['']`` for the one unnamed vehicle)."""
        return [lane.name for lane in self.lanes]

    @property
    def params(self) -> TerrainParams:
        """Return the parameters in force."""
        return self._model.params

    @property
    def rate_hz(self) -> float:
        """Return the configured update rate [Hz]."""
        return self._rate_hz

    @property
    def schedule_rate_hz(self) -> float:
        """Return the tick rate the output dividers are set for: configured or observed [Hz]."""
        return self._schedule_hz

    @property
    def observed_rate_hz(self) -> float | None:
        """Return the tick rate measured from recent tick intervals (median), or None [Hz]."""
        return self._observed_rate_hz

    @property
    def ticks(self) -> int:
        """Count the updates that published so far."""
        return self._index

    def _configure(self) -> None:
        params = self._model.params
        rate_hz = params['update_rate_hz'] if self._fixed_rate_hz is None else self._fixed_rate_hz
        if rate_hz != getattr(self, '_rate_hz', None):
            # A new configured rate: the node's timer changes, the ticks are measured afresh.
            self._tick_dts_s.clear()
            self._observed_rate_hz = None
        self._rate_hz = rate_hz
        self._set_schedule(rate_hz)
        if self._observed_rate_hz is not None:
            self._follow_ticks()
        for lane in self.lanes:
            tracker = lane.tracker
            tracker.max_speed_m_s = params['max_plausible_speed_m_s']
            tracker.max_spin_rad_s = params['max_plausible_spin_rad_s']
            tracker.max_yaw_rate_rad_s = params['max_plausible_yaw_rate_rad_s']
            tracker.max_world_m = params['max_world_coordinate_m']
            tracker.max_lead_s = max(1.0, params['stale_input_timeout_s'])
            tracker.assume_rolling = bool(params['assume_rolling'])
            # Live values (CG, weight, tire) for the loads and rolling spin; names are
            # structural. Each vehicle's own (a fleet's vehicle.* do not change live).
            tracker.params = lane.model.params

    def _set_schedule(self, rate_hz: float) -> None:
        params = self._model.params
        self._schedule_hz = rate_hz
        self._wrench_every = output_divider(rate_hz, params['wrench_rate_hz'])
        self._map_every = output_divider(rate_hz, params['map_rate_hz'])

    def _measure_rate(self, dt_s: float) -> None:
        """Take one tick interval into the observed rate; re-derive the schedule if it is off."""
        dts = self._tick_dts_s
        dts.append(dt_s)
        if len(dts) < RATE_MIN_TICKS:
            return
        # The median: a stalled tick or a burst does not move it.
        self._observed_rate_hz = 1.0 / statistics.median(dts)
        if self._fixed_rate_hz is None:
            self._follow_ticks()

    def _follow_ticks(self) -> None:
        observed, basis = self._observed_rate_hz, self._schedule_hz
        if self._fixed_rate_hz is not None or abs(observed - basis) <= RATE_TOLERANCE * basis:
            return
        # Back to the configured rate once the ticks are near it again.
        near = abs(observed - self._rate_hz) <= RATE_TOLERANCE * self._rate_hz
        self._set_schedule(self._rate_hz if near else observed)

    # --- inputs ----------------------------------------------------------------------------
    def take_joint_state(
        self, msg: Any, stamp_s: float, now_ns: int | None = None, vehicle: str = ''
    ) -> InputStatus | Rejection:
        """
        Take a ``sensor_msgs/JointState`` (see :meth:`InputTracker.add_joint_state`).

        ``now_ns`` is the clock time of its arrival (stamps far ahead of it are
        rejected); the time of the last tick when omitted. ``vehicle`` is the fleet
        vehicle it is of (its name; '' for the one unnamed vehicle). The same for the
        other inputs.
        """
        return self._take('add_joint_state', msg, stamp_s, now_ns, vehicle)

    def take_odometry(
        self, msg: Any, stamp_s: float, now_ns: int | None = None, vehicle: str = ''
    ) -> InputStatus | Rejection:
        """Take a ``nav_msgs/Odometry`` (see :meth:`InputTracker.add_odometry`)."""
        return self._take('add_odometry', msg, stamp_s, now_ns, vehicle)

    def take_pose(
        self, msg: Any, stamp_s: float, now_ns: int | None = None, vehicle: str = ''
    ) -> InputStatus | Rejection:
        """Take a ``geometry_msgs/PoseStamped`` (see :meth:`InputTracker.add_pose`)."""
        return self._take('add_pose', msg, stamp_s, now_ns, vehicle)

    def tracker_of(self, vehicle: str) -> InputTracker:
        """
        Return the input tracker of one vehicle ('' for the one unnamed vehicle).

        Raises
        ------
        KeyError
            For a name that is not one of :attr:`vehicle_names`.

        """
        return self._by_name[vehicle]

    def _take(
        self, method: str, msg: Any, stamp_s: float, now_ns: int | None, vehicle: str
    ) -> InputStatus | Rejection:
        tracker = self._by_name[vehicle]
        add = getattr(tracker, method)
        if now_ns is not None:
            # The clock when the message arrived (the node's, or the bag's receive time): a
            # slow tick must not make the inputs that queued meanwhile look ahead of it.
            tracker.clock_s = int(now_ns) * 1e-9
        status = add(msg, stamp_s)
        if status is InputStatus.CLOCK_RESET:
            self.input_resets += 1
            # The tick before the first of the messages that agreed on the reset.
            clock_s = tracker.last_reset_clock_s
            tick_ns = None if clock_s is None else int(round(clock_s * 1e9))
            self.input_reset_log.append((tick_ns, *tracker.last_reset))
            if self.on_clock_reset == 'keep' and self._last_ns is not None:
                # A new time origin of the inputs: from here on their stamps count from the
                # clock of the last tick, so that they are fresh; the soil stays.
                tracker.stamp_offset_s = self._last_ns * 1e-9 - stamp_s
                tracker.clear()
                add(msg, stamp_s)
            else:
                # The simulator started over: so does the soil.
                self._reset_soil()
        return status

    def _reset_soil(self) -> None:
        self._soil.reset()
        self._map_job = None

    def input_reset_note(self, start_ns: int) -> str:
        """
        Say in one line when the input stamps jumped back and what became of the soil.

        ``t`` is the clock time of the tick before the first reset, from ``start_ns``.
        """
        log = self.input_reset_log
        tick_ns, topic, old_s, new_s = log[0]
        at_s = 0.0 if tick_ns is None else (tick_ns - start_ns) * 1e-9
        times = f' {len(log)} times, first' if len(log) > 1 else ''
        soil = 'soil reset' if self.on_clock_reset == 'reset' else 'soil kept'
        return (
            f'input stamps jumped back{times} at t={at_s:.2f} s ({topic}: {old_s:.3f} s -> '
            f'{new_s:.3f} s; simulator reset?): {soil}'
        )

    @property
    def last_input_reset_s(self) -> float | None:
        """Return the input stamp that the newest input reset jumped back to, or None [s]."""
        return self.input_reset_log[-1][3] if self.input_reset_log else None

    def close(self) -> None:
        """Close the soil's spill store (its files are removed); the soil in memory stays."""
        self._soil.close()

    def set_parameters(self, changes: Mapping[str, Any]) -> None:
        """Queue validated parameter changes; they apply at the start of the next step."""
        self._pending.update(changes)

    def _apply_pending(self) -> str | None:
        changes, self._pending = self._pending, {}
        try:
            self._soil.update_parameters(changes)
        except ParamError as err:
            return f'parameter change not applied: {err}'
        self._configure()
        return None

    # --- the update --------------------------------------------------------------------------
    def skip_to(self, now_ns: int) -> None:
        """
        Take ``now_ns`` as the time of the last update without updating (a skipped gap).

        The next :meth:`tick` steps by its time since ``now_ns``; the tracker's clock moves
        with it, so that the inputs after the gap are not taken as ahead of the clock.
        """
        self._last_ns = int(now_ns)
        for tracker in self._trackers:
            tracker.clock_s = self._last_ns * 1e-9

    def tick(self, now_ns: int) -> Tick | None:
        """
        One update at clock time ``now_ns``.

        Returns
        -------
        Tick or None
            None when no time passed since the previous update (nothing to do).

        """
        now_ns = int(now_ns)
        previous, self._last_ns = self._last_ns, now_ns
        dt_s = 1.0 / self._rate_hz if previous is None else (now_ns - previous) * 1e-9
        for tracker in self._trackers:
            tracker.clock_s = now_ns * 1e-9
        if dt_s < 0.0:
            if self.on_clock_reset == 'reset':
                self._reset_soil()
            # The inputs follow the clock back: stamps count from it again.
            for tracker in self._trackers:
                tracker.stamp_offset_s = 0.0
                tracker.clear()
            self.clock_resets += 1
            return Tick(
                self._index, now_ns, dt_s, TickStatus.CLOCK_RESET, None, None, range(0), None
            )
        if dt_s == 0.0:
            return None
        if previous is not None:
            self._measure_rate(dt_s)
        notice = self._apply_pending() if self._pending else None
        now_s = now_ns * 1e-9
        started_s = time.perf_counter()
        timeout_s = self.params['stale_input_timeout_s']
        if self._fleet is None:
            result, stale, error = step_or_zero(
                self._model, self._tracker, now_s, dt_s, timeout_s
            )
            results, stales = [result], [stale]
        else:
            results, stales, error = fleet_step_or_zero(
                self._fleet, self._trackers, now_s, dt_s, timeout_s
            )
        step_wall_s = time.perf_counter() - started_s
        statuses = [
            TickStatus.MODEL_ERROR
            if error is not None
            else TickStatus.STALE
            if stale
            else TickStatus.STEPPED
            for stale in stales
        ]
        status = (
            TickStatus.MODEL_ERROR
            if error is not None
            else TickStatus.STALE
            if all(stales)
            else TickStatus.STEPPED
        )
        index = self._index
        self._index += 1
        # Staggered over the wheels of all vehicles, so that a fleet sends as few per tick.
        wheels = wrench_wheels(index, self._n_wheels, self._wrench_every)
        lanes = tuple(
            LaneTick(lane.name, st, r, wheels_of_lane(wheels, lane.offset, len(lane.wheel_frames)))
            for lane, st, r in zip(self.lanes, statuses, results)
        )
        return Tick(
            index,
            now_ns,
            dt_s,
            status,
            results[0],
            error,
            lanes[0].wrench_wheels,
            self._advance_map(index, now_s),
            notice,
            step_wall_s if status is TickStatus.STEPPED else None,
            lanes,
        )

    def _advance_map(self, index: int, now_s: float) -> Any:
        if index % self._map_every == 0 and self._map_job is None:
            # Around the first vehicle whose pose is known.
            poses = (t.vehicle_pose() for t in self._trackers)
            pose = next((p for p in poses if p is not None), None)
            if pose is not None:
                self._map_job = SoilMapJob(
                    self._model,
                    (pose[0], pose[1]),
                    self.params['map_radius_m'],
                    now_s,
                    self._topics.world_frame,
                )
        if self._map_job is None:
            return None
        cloud = self._map_job.advance(self._types, self._map_tiles)
        if self._map_job.done:
            self._map_job = None
        return cloud
