"""
The terrain_soil ROS 2 node: deformable-soil resistance served to a vehicle simulator.

The node is an adapter and nothing more. Its subscriptions hand JointState,
Odometry and PoseStamped messages to the :class:`~terrain_soil.bridge.loop.LoopCore`
(queued while a step holds it); a timer on the node's clock (``/clock`` drives it
under ``use_sim_time``), or with ``loop_thread`` a thread on a steady clock
(:mod:`terrain_soil.ros.loop_thread`), calls :meth:`~terrain_soil.bridge.loop.LoopCore.tick`
and publishes what the tick says goes out. The evaluator drives the same loop core from
bag time. Every parameter is declared from :data:`terrain_soil.core.params.SCHEMA`
(:mod:`terrain_soil.ros.parameters`) and validated at start-up and on every set.

The node stays up and answers whatever a step costs: :func:`spin` starts the loop
thread and runs the rest on a :class:`~terrain_soil.ros.executor.LoopExecutor`, the tick
timer and the inputs in one callback group (on the spin thread while steps are fast, on a
worker when they are slow), the soil services in another (on a worker), the parameter
services and ``/clock`` in the node's default group and the diagnostics, on a
steady clock, in a fourth (on the spin thread); a lock guards the loop core where
a service touches it, and a save or load holds it only to copy or swap the state. An
exception out of any callback is logged (throttled), counted in the diagnostics
and survived.

Run it as ``ros2 run terrain_soil terrain_soil_node --ros-args --params-file
<share>/config/stryker_cl.yaml`` or, from a pip install, ``terrain_soil_node
--ros-args --params-file config/stryker_cl.yaml``; see ``docs/node.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
import signal
import sys
import threading
import time
import traceback
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from sensor_msgs.msg import JointState, PointCloud2
from std_srvs.srv import Trigger
from terrain_soil.bridge.inputs import InputStatus, InputTracker, Rejection
from terrain_soil.bridge.loop import LoopCore, TickStatus
from terrain_soil.bridge.messages import stamp_to_s
from terrain_soil.bridge.topics import load_topic_config, msg_config_dir, TopicConfig, TopicSpec
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import NODE_NAME, ParamError, TerrainParams, validate
from terrain_soil.core.soil_codes import split_code_changes
from terrain_soil.core.soil_state import read_soil_state, SoilStateError, write_soil_state
from terrain_soil.core.warm_up import freeze_start_up_objects
from terrain_soil.ros.diagnostics import (
    clock_note,
    diagnostic_array,
    diagnostic_statuses,
    input_status,
    LoopStats,
    time_base_note,
)
from terrain_soil.ros.executor import LoopExecutor
from terrain_soil.ros.loop_thread import InputHandoff, LoopThread, TickTimer
from terrain_soil.ros.message_types import MESSAGE_TYPES
from terrain_soil.ros.parameters import (
    code_changes,
    coerce_numbers,
    declare_code_parameters,
    declare_schema_parameters,
    schema_changes,
)
from terrain_soil.ros.qos import qos_profile
from terrain_soil.ros.signals import FirstInterrupt, ignore_signals, wants_help
from terrain_soil.ros.vehicle_io import publisher_of, VehiclePublishers

__all__ = ['TerrainSoilNode', 'USAGE', 'main', 'make_executor', 'spin']

#: What ``terrain_soil_node --help`` prints.
USAGE = """\
usage: terrain_soil_node [-h] [--ros-args [--params-file FILE] [-p name:=value] ...]

The terrain_soil ROS 2 node: deformable-soil resistance (sinkage, forces, power and
energy per wheel) for a vehicle simulator. It subscribes to the vehicle's JointState
and Odometry and publishes per-wheel wrenches, an all-wheel snapshot, vehicle totals,
a soil map and diagnostics (topics in msg_config/topics.yaml); services ~/reset_soil,
~/save_soil and ~/load_soil keep or restore the soil state.

options:
  -h, --help                  print this text and exit
  --ros-args ...              ROS arguments, handed to rclpy, among them:
    --params-file FILE        a ROS 2 parameters file, e.g. config/stryker_cl.yaml
    -p name:=value            one parameter, e.g. -p update_rate_hz:=200.0
    -p use_sim_time:=true     run on /clock (a simulator, the demo vehicle, a bag player)

The parameters, with units, defaults and ranges: python -m terrain_soil.core.params --markdown
More in docs/node.md."""

# Repeated warnings of one kind are logged at most this often [s].
_LOG_THROTTLE_S = 5.0
_SOIL_STATE_FILE = 'soil_state_file'
# Files of rclpy's executor machinery, whose frames come before a callback's in a traceback.
_EXECUTOR_FILES = ('rclpy/executors.py', 'rclpy/task.py', 'concurrent/futures/thread.py')
# A model step this long [s] would hold up the spin thread: the next ticks run on a worker.
_SLOW_STEP_S = 0.02
# Consecutive inputs in another time base than the node clock before the node says so.
_TIME_BASE_STREAK = 3


class TerrainSoilNode(Node):
    """
    The ``terrain_soil`` node.

    Parameters
    ----------
    topic_config : TopicConfig, optional
        Topics, QoS and frames (``msg_config/topics.yaml`` when omitted), e.g.
        with the PoseStamped input on (:meth:`TopicConfig.with_pose_topic`).
    **kwargs
        Passed to :class:`rclpy.node.Node` (``parameter_overrides``, ``context``, ...).

    Raises
    ------
    ParamError
        When a parameter from ``--params-file`` or the overrides is unknown, of the
        wrong type, out of range or inconsistent; the message names it and the fix.

    """

    def __init__(self, *, topic_config: TopicConfig | None = None, **kwargs: Any) -> None:
        # The overrides are declared as given, so that their names and values can be
        # read with the public API; declare_schema_parameters redeclares them.
        super().__init__(NODE_NAME, automatically_declare_parameters_from_overrides=True, **kwargs)
        self._values = declare_schema_parameters(self)
        self._config = topic_config or load_topic_config()
        self._core = LoopCore(
            TerrainParams.from_mapping(self._values), self._config, MESSAGE_TYPES
        )
        self._stats = LoopStats(1.0 / self._values['update_rate_hz'])
        self._seen_counts: dict[str, dict[str, int]] = {}
        self._log_next_s: dict[str, float] = {}
        # The loop core: held by the tick and the inputs, and by the services that touch it.
        self._lock = threading.Lock()
        self._inputs = InputHandoff(self._lock)
        # Accepted parameter changes, handed to the loop core by the next tick.
        self._pending_lock = threading.Lock()
        self._pending: dict[str, Any] = {}
        # terrain.codes.<name>.saturation_pct, from the map's table; given values apply at tick 1.
        self._pending.update(declare_code_parameters(self, self._core.model.grid.soil_codes))
        # (node clock [ns], steady time [s]) of the last change of the node clock seen.
        self._clock_seen = (self.get_clock().now().nanoseconds, time.monotonic())
        # The inputs' time base against the node clock: current note, its streak, kinds logged.
        self._time_base = ('', '', 0)
        self._time_base_logged: set[str] = set()
        # Wall time of the newest model step [s]: a slow one moves the loop off the spin thread.
        self._step_wall_s = 0.0
        self._loop_group = MutuallyExclusiveCallbackGroup()
        self._service_group = MutuallyExclusiveCallbackGroup()
        self._diagnostics_group = MutuallyExclusiveCallbackGroup()

        # One set of outputs and inputs per vehicle (one, or a fleet's: vehicles.names).
        self._vehicle_pubs = [VehiclePublishers(self, lane) for lane in self._core.lanes]
        self._diagnostics_pub = publisher_of(self, DiagnosticArray, self._config.diagnostics)
        self._map_pub = publisher_of(self, PointCloud2, self._config.soil_map)
        for lane in self._core.lanes:
            for msg_type, spec, take in (
                (JointState, lane.topics.joint_states, 'take_joint_state'),
                (Odometry, lane.topics.odometry, 'take_odometry'),
                (PoseStamped, lane.topics.pose, 'take_pose'),
            ):
                if spec.topic:
                    self._subscription(msg_type, spec, self._on_input(spec.key, take, lane.name))

        for name, handler in (
            ('reset_soil', self._on_reset_soil),
            ('save_soil', self._on_save_soil),
            ('load_soil', self._on_load_soil),
        ):
            self.create_service(
                Trigger,
                f'~/{name}',
                self._guarded_service(name, handler),
                callback_group=self._service_group,
            )

        # Integers for doubles (`ros2 param set ... update_rate_hz 500`) become doubles first.
        self.add_pre_set_parameters_callback(coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._ticker = TickTimer(self._tick_timer, self.destroy_timer)
        # Ticks on a steady clock once started (spin does); until then and on /clock the timer.
        self._loop_thread = LoopThread(
            self._on_tick,
            self._stats.period_s,
            should_tick=lambda: not self.get_clock().ros_time_is_active,
            on_mode=self._ticker.hand_over,
            alive=self.context.ok,
            on_error=lambda err: self.report_callback_error(err, 'tick'),
        )
        # On a steady clock: a stopped /clock must not stop the diagnostics that say so.
        self.create_timer(
            1.0,
            self._guarded('diagnostics', self._on_diagnostics),
            callback_group=self._diagnostics_group,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )

        lanes = self._core.lanes
        wheels = sum(len(lane.wheel_names) for lane in lanes)
        fleet = f'{len(lanes)} vehicles ({", ".join(self._core.vehicle_names)}), ' * (
            self._core.fleet is not None
        )
        self.get_logger().info(
            f'{fleet}{wheels} wheels at {self._values["update_rate_hz"]:g} Hz, grid '
            f'{self._values["grid.resolution_m"]:g} m, topics from {msg_config_dir()}'
        )

    # --- set-up helpers ------------------------------------------------------------------
    def _subscription(self, msg_type: Any, spec: TopicSpec, callback: Any) -> Any:
        """Create a subscription of one input; its QoS may be overridden by parameters."""
        return self.create_subscription(
            msg_type,
            spec.topic,
            self._guarded(spec.topic, callback),
            qos_profile(spec.qos),
            qos_overriding_options=QoSOverridingOptions.with_default_policies(),
            callback_group=self._loop_group,
        )

    def _tick_timer(self) -> Any:
        """Create the update timer on the node clock, in the loop's callback group."""
        return self.create_timer(
            self._stats.period_s, self._guarded('tick', self._on_tick), self._loop_group
        )

    def _guarded(self, name: str, callback: Callable[..., None]) -> Callable[..., None]:
        """Wrap a callback so that an exception out of it is logged and counted, not raised."""

        def guarded(*args: Any) -> None:
            try:
                callback(*args)
            except Exception as err:  # noqa: BLE001 - nothing may end the node
                self.report_callback_error(err, name)

        return guarded

    def _guarded_service(self, name: str, handler: Callable[..., Any]) -> Callable[..., Any]:
        """Wrap a Trigger service so that an exception is answered, logged and counted."""

        def guarded(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            try:
                return handler(request, response)
            except Exception as err:  # noqa: BLE001 - the caller gets an answer, the node stays
                self.report_callback_error(err, f'~/{name}')
                response.success = False
                response.message = f'{name} failed: {type(err).__name__}: {err}'
                return response

        return guarded

    def report_callback_error(self, err: Exception, where: str | None = None) -> None:
        """
        Log (throttled) and count an exception that came out of a callback; the node carries on.

        Parameters
        ----------
        err : Exception
            What was raised.
        where : str, optional
            The callback (a topic, 'tick', a service); taken from the traceback when omitted,
            e.g. ``TimeSource.clock_callback`` for a ``/clock`` that rclpy cannot take.

        """
        where = where or _raised_in(err)
        text = f'{where}: {type(err).__name__}: {err}'
        self._stats.record_callback_error(text)
        self._warn_throttled(
            f'callback:{where}:{type(err).__name__}', f'callback failed, node carries on: {text}'
        )

    # --- properties for tests and tools --------------------------------------------------------
    @property
    def core(self) -> LoopCore:
        """Return the loop core the node drives."""
        return self._core

    @property
    def model(self) -> TerrainModel:
        """Return the terrain model the node steps."""
        return self._core.model

    @property
    def tracker(self) -> InputTracker:
        """Return the input tracker fed by the subscriptions."""
        return self._core.tracker

    @property
    def loop_stats(self) -> LoopStats:
        """Return the timing and error counts of the update loop."""
        return self._stats

    @property
    def timer_period_s(self) -> float:
        """Return the period of the current update timer [s]."""
        return self._ticker.timer.timer_period_ns * 1e-9

    def soil_state_path(self) -> Path:
        """Return the ``soil_state_file`` parameter, '~' expanded."""
        return Path(self.get_parameter(_SOIL_STATE_FILE).value).expanduser()

    # --- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Accept a candidate set only if the schema validates it against the current values."""
        try:
            validate(schema_changes(parameters), base=self._values)
            split_code_changes(code_changes(parameters), self._terrain_map())
        except ParamError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """Queue accepted values for the loop core's next tick; a new rate gets a new timer now."""
        changes = schema_changes(parameters)
        codes = code_changes(parameters)
        if codes:
            with self._pending_lock:
                self._pending.update(codes)
        if not changes:
            return
        self._values = validate(changes, base=self._values)
        # The tick may be running: it takes the changes when it next starts.
        with self._pending_lock:
            self._pending.update(changes)
        period_s = 1.0 / self._values['update_rate_hz']
        if period_s != self._stats.period_s:
            # Only a rate that changed: a new timer costs ticks.
            self._stats.period_s = period_s
            self._ticker.replace()
            self._loop_thread.period_s = period_s

    def _terrain_map(self) -> Any:
        """Return the model's terrain-code map, None without ``soil.map_file`` (immutable)."""
        codes = self._core.model.grid.soil_codes
        return None if codes is None else codes.terrain_map

    # --- inputs ------------------------------------------------------------------------
    def _on_input(self, key: str, method: str, vehicle: str) -> Callable[[Any], None]:
        """Return the callback of one input of one vehicle ('' for the one unnamed vehicle)."""
        topic = f'{vehicle}/{key}' if vehicle else key

        def take(msg: Any, stamp_s: float, now_ns: int | None) -> Any:
            # The loop core's method looked up on each message (tests replace it).
            take_input = getattr(self._core, method)
            if vehicle:
                return take_input(msg, stamp_s, now_ns, vehicle=vehicle)
            return take_input(msg, stamp_s, now_ns)

        return lambda msg: self._take(topic, take, msg)

    def _take(self, topic: str, take: Callable[[Any, float, Any], Any], msg: Any) -> None:
        stamp_s = stamp_to_s(msg.header.stamp)
        self._check_time_base(stamp_s)
        # The clock of the message's arrival (none yet under sim time before the first /clock).
        now_ns = self.get_clock().now().nanoseconds or None
        # Queued instead while a step holds the core: the spin thread does not wait for it.
        taken = self._inputs.take(topic, take, msg, stamp_s, now_ns)
        if taken is not None:
            self._took(*taken)

    def _took(self, topic: str, status: InputStatus | Rejection) -> None:
        if status is InputStatus.CLOCK_RESET:
            self.get_logger().warn(
                f'{topic}: input clock jumped back (simulator reset); soil reset'
            )
        elif isinstance(status, Rejection):
            self._warn_throttled(status.kind, f'input rejected: {status.detail}')

    def _check_time_base(self, stamp_s: float) -> None:
        """Compare a raw input stamp with the node clock; say once what to set if they differ."""
        clock = self.get_clock()
        found = time_base_note(
            stamp_s,
            clock.now().nanoseconds * 1e-9,
            sim_time=clock.ros_time_is_active,
            tolerance_s=self._values['stale_input_timeout_s'],
        )
        kind, note = found if found is not None else ('', '')
        streak = self._time_base[2] + 1 if kind and kind == self._time_base[0] else 1
        self._time_base = (kind, note, streak)
        if kind and streak >= _TIME_BASE_STREAK and kind not in self._time_base_logged:
            self._time_base_logged.add(kind)
            self.get_logger().warn(note)

    def time_base_note(self) -> str:
        """Return what the newest inputs' stamps say about the time base, '' when they fit."""
        kind, note, streak = self._time_base
        return note if kind and streak >= _TIME_BASE_STREAK else ''

    def _warn_throttled(self, key: str, message: str) -> None:
        # rclpy's own throttling inspects the caller's frame on every call (~0.5 ms).
        now_s = time.monotonic()
        if now_s >= self._log_next_s.get(key, 0.0):
            self._log_next_s[key] = now_s + _LOG_THROTTLE_S
            self.get_logger().warn(message)

    # --- the loop -------------------------------------------------------------------------
    @property
    def loop_group(self) -> MutuallyExclusiveCallbackGroup:
        """Return the callback group of the tick timer and the inputs."""
        return self._loop_group

    @property
    def service_group(self) -> MutuallyExclusiveCallbackGroup:
        """Return the callback group of the soil services (reset, save, load)."""
        return self._service_group

    @property
    def steps_are_slow(self) -> bool:
        """Tell whether the newest model step took so long that ticks go to a worker thread."""
        return self._step_wall_s > max(_SLOW_STEP_S, self._stats.period_s)

    def _on_tick(self) -> None:
        """One update of the loop core at the node clock's time; publish what it sends."""
        now_ns = self.get_clock().now().nanoseconds
        self._note_clock(now_ns)
        self._run_tick(now_ns)

    def _run_tick(self, now_ns: int) -> None:
        """One update of the loop core at ``now_ns``; publish what it sends."""
        started_s = time.perf_counter()
        with self._pending_lock:
            changes, self._pending = self._pending, {}
        with self._lock:
            taken = self._inputs.drain()
            if changes:
                self._core.set_parameters(changes)
            tick = self._core.tick(now_ns)
        for topic, status in taken:
            self._took(topic, status)
        if tick is None:
            return
        self._step_wall_s = tick.step_wall_s or 0.0
        if tick.status is TickStatus.CLOCK_RESET:
            self.get_logger().warn(
                'node clock jumped back (simulator reset); soil and inputs reset'
            )
        else:
            self._publish(tick)
        if tick.error is not None:
            self._warn_throttled('model_error', f'model step failed: {tick.error}')
        if tick.notice is not None:
            self.get_logger().error(tick.notice)
        self._stats.record(tick, time.perf_counter() - started_s, tick.step_wall_s)

    def _publish(self, tick: Any) -> None:
        for pubs, lane_tick in zip(self._vehicle_pubs, tick.lanes):
            pubs.publish(lane_tick, tick.time_s)
        if tick.soil_map is not None:
            self._map_pub.publish(tick.soil_map)

    @property
    def loop_thread(self) -> LoopThread:
        """Return the thread that ticks the loop once started; the timer does until then."""
        return self._loop_thread

    def destroy_node(self) -> None:
        """Stop the loop thread, then destroy the node (:meth:`rclpy.node.Node.destroy_node`)."""
        self._loop_thread.stop()
        with self._lock:
            self._core.close()
        super().destroy_node()

    def _note_clock(self, now_ns: int) -> None:
        """Remember when (steady time) the node clock last moved."""
        if now_ns != self._clock_seen[0]:
            self._clock_seen = (now_ns, time.monotonic())

    def _on_diagnostics(self) -> None:
        clock = self.get_clock()
        now_ns = clock.now().nanoseconds
        self._note_clock(now_ns)
        now_s = now_ns * 1e-9
        frozen_s = time.monotonic() - self._clock_seen[1]
        observed_rate_hz = self._core.observed_rate_hz
        # Read without the lock, so that diagnostics go out while a (slow) step runs: counts,
        # stamps and sizes, each read whole.
        first, *others = self._core.lanes
        window = self._stats.take_window(now_s)
        inputs = {
            'stale_timeout_s': self._values['stale_input_timeout_s'],
            'time_base_note': self.time_base_note(),
        }
        statuses = diagnostic_statuses(
            window,
            self._stats,
            first.tracker,
            self._core.model,
            target_rate_hz=self._values['update_rate_hz'],
            input_age_s=first.tracker.input_age_s(now_s),
            new_rejections=self._new_rejections(first),
            pose_topic=first.topics.pose.topic,
            sim_time=clock.ros_time_is_active,
            clock_note=clock_note(clock.ros_time_is_active, now_s, frozen_s),
            observed_rate_hz=observed_rate_hz,
            ticked_by='loop thread' if self._loop_thread.driving else 'timer',
            vehicle=first.name,
            **inputs,
        )
        # A fleet: one inputs status per vehicle, after the first's, in the one array.
        statuses[2:2] = [
            input_status(
                lane.tracker,
                window,
                self._stats,
                input_age_s=lane.tracker.input_age_s(now_s),
                new_rejections=self._new_rejections(lane),
                pose_topic=lane.topics.pose.topic,
                vehicle=lane.name,
                **inputs,
            )
            for lane in others
        ]
        self._diagnostics_pub.publish(diagnostic_array(statuses, clock.now().to_msg()))

    def _new_rejections(self, lane: Any) -> dict[str, int]:
        """Count one vehicle's input rejections per kind since the previous diagnostics."""
        counts = dict(lane.tracker.counts)
        seen = self._seen_counts.get(lane.name, {})
        self._seen_counts[lane.name] = counts
        return {k: n - seen.get(k, 0) for k, n in counts.items() if n > seen.get(k, 0)}

    # --- services --------------------------------------------------------------------------
    def _on_reset_soil(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        with self._lock:
            self._core.soil_model.reset()
        response.success = True
        response.message = 'soil reset to undisturbed, energies to zero'
        return response

    def _on_save_soil(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        path = self.soil_state_path()
        # Copy on write: the moment is taken under the lock in microseconds, the soil copied
        # in chunks of a millisecond each under it, the file written outside it.
        with self._lock:
            pending = self._core.soil_model.begin_snapshot()
        try:
            write_soil_state(pending.collect(self._lock), path)
        except (OSError, ValueError) as err:
            response.success = False
            response.message = f'could not save the soil state to {path}: {err}'
            return response
        response.success = True
        response.message = f'soil state saved to {path}'
        return response

    def _on_load_soil(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        path = self.soil_state_path()
        try:
            # Read, validated and built into a grid off the loop; the loop waits for the swap.
            prepared = self._core.soil_model.prepare_state(read_soil_state(path))
            with self._lock:
                full = self._core.soil_model.swap_state(prepared)
        except (SoilStateError, OSError, ValueError) as err:
            response.success = False
            response.message = f'soil state unchanged: {err}'
            return response
        response.success = True
        response.message = f'soil state loaded from {path}'
        if not full:
            response.message += (
                ' (a file of the older format, the soil only: model time and energies kept)'
            )
        return response


def _raised_in(err: BaseException) -> str:
    """Name the callback an exception came out of: the first frame past rclpy's executor."""
    codes = [frame.f_code for frame, _ in traceback.walk_tb(err.__traceback__)]
    executor = [
        i for i, c in enumerate(codes) if c.co_filename.endswith(_EXECUTOR_FILES)
    ]
    inner = codes[executor[-1] + 1:] if executor else codes[-1:]
    return inner[0].co_qualname if inner else 'a callback'


def make_executor(node: TerrainSoilNode, context: Any = None) -> LoopExecutor:
    """Return the executor :func:`spin` expects for ``node`` (see :class:`LoopExecutor`)."""
    return LoopExecutor(node, context=context)


def spin(node: TerrainSoilNode, executor: Executor) -> None:
    """
    Spin ``node`` on ``executor`` until its context shuts down; no exception of a callback ends it.

    An exception out of a callback that the node does not guard itself (rclpy's
    ``/clock`` subscription, e.g. for a negative ``sec``) is logged, throttled, and
    counted in the diagnostics. KeyboardInterrupt and ExternalShutdownException
    pass, for :func:`main` to shut down on.
    """
    context = executor.context
    # With loop_thread the ticks on a thread of their own (stopped by destroy_node).
    if node.model.params['loop_thread']:
        node.loop_thread.start()
    while context.ok():
        try:
            # No timeout, as Executor.spin: a timeout adds a timer to every wait.
            executor.spin_once()
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception as err:  # noqa: BLE001 - nothing may end the node
            node.report_callback_error(err)


def main(args: list[str] | None = None) -> int:
    """
    Run the node until shutdown: ``ros2 run terrain_soil terrain_soil_node``.

    Entry point of the ``terrain_soil_node`` console script. ``-h`` or ``--help``
    (outside ``--ros-args``) prints :data:`USAGE` and returns without starting rclpy.
    Only the first SIGINT raises KeyboardInterrupt, and after the first SIGINT or
    SIGTERM further ones are ignored while the node is destroyed and rclpy shut
    down: ``ros2 launch`` forwards a second SIGINT, which would otherwise interrupt
    ``destroy_node`` with a KeyboardInterrupt traceback.

    Parameters
    ----------
    args : list of str, optional
        Command line, program name first; ``sys.argv`` when omitted.

    Returns
    -------
    int
        0 after ``--help`` and after a shutdown, also one by Ctrl-C or SIGTERM (a stop
        that was asked for is a normal end, which ``ros2 launch`` does not report as a
        failure, where 130 would be); 2 when the arguments or parameters are invalid
        (one log line says why).

    """
    argv = list(sys.argv if args is None else args)
    if wants_help(argv):
        print(USAGE)
        return 0
    # rclpy's handler (installed by init) shuts the context down and then calls this one:
    # a second SIGINT while the first one's KeyboardInterrupt unwinds raises nothing.
    previous = signal.signal(signal.SIGINT, FirstInterrupt())
    try:
        rclpy.init(args=args)
    except RuntimeError as err:
        signal.signal(signal.SIGINT, previous)
        # rcl says where in its C sources it failed; the user needs the first clause only.
        reason = str(err).split(', at /')[0]
        rclpy.logging.get_logger(NODE_NAME).fatal(f'invalid arguments: {reason}')
        return 2
    try:
        node = TerrainSoilNode()
    except ParamError as err:
        rclpy.logging.get_logger(NODE_NAME).fatal(f'invalid parameters: {err}')
        rclpy.try_shutdown()
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        ignore_signals()
        rclpy.try_shutdown()
        return 0
    executor = make_executor(node)
    # Later full collections walk only what the run makes, not rclpy's and numba's objects.
    freeze_start_up_objects()
    try:
        executor.add_node(node)
        spin(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        ignore_signals()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
