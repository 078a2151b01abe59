"""
The terrain_soil ROS 2 node: deformable-soil resistance served to a vehicle simulator.

The node is an adapter and nothing more. Its subscriptions hand JointState,
Odometry and PoseStamped messages to the :class:`~terrain_soil.bridge.loop.LoopCore`;
a timer on the node's clock (so that ``use_sim_time`` and ``/clock`` drive it)
calls :meth:`~terrain_soil.bridge.loop.LoopCore.tick` and publishes what the tick
says goes out. The evaluator drives the same loop core from bag time. Every
parameter is declared from :data:`terrain_soil.core.params.SCHEMA`
(:mod:`terrain_soil.ros.parameters`) and validated at start-up and on every set.

Run it as ``ros2 run terrain_soil terrain_soil_node --ros-args --params-file
<share>/config/stryker_cl.yaml`` or, from a pip install, ``terrain_soil_node
--ros-args --params-file config/stryker_cl.yaml``; see ``docs/node.md``.
"""

from __future__ import annotations

from pathlib import Path
import signal
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from terrain_soil.bridge.inputs import InputStatus, InputTracker, Rejection
from terrain_soil.bridge.loop import LoopCore, TickStatus
from terrain_soil.bridge.messages import layout_yaml, stamp_to_s
from terrain_soil.bridge.topics import load_topic_config, msg_config_dir, TopicConfig, TopicSpec
from terrain_soil.core.grid import SoilStateError
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import NODE_NAME, ParamError, TerrainParams, validate
from terrain_soil.ros.diagnostics import diagnostic_array, diagnostic_statuses, LoopStats
from terrain_soil.ros.message_types import MESSAGE_TYPES
from terrain_soil.ros.parameters import coerce_numbers, declare_schema_parameters, schema_changes
from terrain_soil.ros.qos import qos_profile

__all__ = ['TerrainSoilNode', 'USAGE', 'main']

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
        self._seen_counts: dict[str, int] = {}
        self._log_next_s: dict[str, float] = {}

        names = self._core.model.wheel_names
        self._wrench_pubs = [
            self._publisher(WrenchStamped, self._config.wheel_wrench, wheel=w) for w in names
        ]
        self._snapshot_pub = self._publisher(Float64MultiArray, self._config.wheel_snapshot)
        self._totals_pub = self._publisher(Float64MultiArray, self._config.vehicle_totals)
        self._layout_pub = self._publisher(String, self._config.layout)
        self._diagnostics_pub = self._publisher(DiagnosticArray, self._config.diagnostics)
        self._map_pub = self._publisher(PointCloud2, self._config.soil_map)

        self._subscription(JointState, self._config.joint_states, self._on_joint_state)
        self._subscription(Odometry, self._config.odometry, self._on_odometry)
        if self._config.pose.topic:
            self._subscription(PoseStamped, self._config.pose, self._on_pose)

        self.create_service(Trigger, '~/reset_soil', self._on_reset_soil)
        self.create_service(Trigger, '~/save_soil', self._on_save_soil)
        self.create_service(Trigger, '~/load_soil', self._on_load_soil)

        # Integers for doubles (`ros2 param set ... update_rate_hz 500`) become doubles first.
        self.add_pre_set_parameters_callback(coerce_numbers)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._timer = self.create_timer(self._stats.period_s, self._on_tick)
        self.create_timer(1.0, self._on_diagnostics)

        # Latched (transient local): sent once, late subscribers still get it.
        self._layout_pub.publish(String(data=layout_yaml(names, self._config)))
        self.get_logger().info(
            f'{len(names)} wheels at {self._values["update_rate_hz"]:g} Hz, grid '
            f'{self._values["grid.resolution_m"]:g} m, topics from {msg_config_dir()}'
        )

    # --- set-up helpers ------------------------------------------------------------------
    def _publisher(self, msg_type: Any, spec: TopicSpec, **names: str) -> Any:
        """Create a publisher of one output of the topic config ({wheel} filled in)."""
        return self.create_publisher(msg_type, spec.name(**names), qos_profile(spec.qos))

    def _subscription(self, msg_type: Any, spec: TopicSpec, callback: Any) -> Any:
        """Create a subscription of one input; its QoS may be overridden by parameters."""
        return self.create_subscription(
            msg_type,
            spec.topic,
            callback,
            qos_profile(spec.qos),
            qos_overriding_options=QoSOverridingOptions.with_default_policies(),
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
        return self._timer.timer_period_ns * 1e-9

    def soil_state_path(self) -> Path:
        """Return the ``soil_state_file`` parameter, '~' expanded."""
        return Path(self.get_parameter(_SOIL_STATE_FILE).value).expanduser()

    # --- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Accept a candidate set only if the schema validates it against the current values."""
        try:
            validate(schema_changes(parameters), base=self._values)
        except ParamError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        """Hand accepted values to the loop core; a new update rate gets a new timer now."""
        changes = schema_changes(parameters)
        if not changes:
            return
        self._values = validate(changes, base=self._values)
        self._core.set_parameters(changes)
        if 'update_rate_hz' in changes:
            self._stats.period_s = 1.0 / self._values['update_rate_hz']
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(self._stats.period_s, self._on_tick)

    # --- inputs ------------------------------------------------------------------------
    def _on_joint_state(self, msg: JointState) -> None:
        self._take('joint_states', self._core.take_joint_state(msg, stamp_to_s(msg.header.stamp)))

    def _on_odometry(self, msg: Odometry) -> None:
        self._take('odometry', self._core.take_odometry(msg, stamp_to_s(msg.header.stamp)))

    def _on_pose(self, msg: PoseStamped) -> None:
        self._take('pose', self._core.take_pose(msg, stamp_to_s(msg.header.stamp)))

    def _take(self, topic: str, status: InputStatus | Rejection) -> None:
        if status is InputStatus.CLOCK_RESET:
            self.get_logger().warn(
                f'{topic}: input clock jumped back (simulator reset); soil reset'
            )
        elif isinstance(status, Rejection):
            self._warn_throttled(status.kind, f'input rejected: {status.detail}')

    def _warn_throttled(self, key: str, message: str) -> None:
        # rclpy's own throttling inspects the caller's frame on every call (~0.5 ms).
        now_s = time.monotonic()
        if now_s >= self._log_next_s.get(key, 0.0):
            self._log_next_s[key] = now_s + _LOG_THROTTLE_S
            self.get_logger().warn(message)

    # --- the loop -------------------------------------------------------------------------
    def _on_tick(self) -> None:
        """One update of the loop core at the node clock's time; publish what it sends."""
        started_s = time.perf_counter()
        tick = self._core.tick(self.get_clock().now().nanoseconds)
        if tick is None:
            return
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
        self._snapshot_pub.publish(tick.snapshot_msg(MESSAGE_TYPES))
        self._totals_pub.publish(tick.totals_msg(MESSAGE_TYPES))
        for i, msg in tick.wrench_msgs(MESSAGE_TYPES, self._core.wheel_frames):
            self._wrench_pubs[i].publish(msg)
        if tick.soil_map is not None:
            self._map_pub.publish(tick.soil_map)

    def _on_diagnostics(self) -> None:
        now_s = self.get_clock().now().nanoseconds * 1e-9
        tracker = self._core.tracker
        counts = dict(tracker.counts)
        new = {
            k: n - self._seen_counts.get(k, 0)
            for k, n in counts.items()
            if n > self._seen_counts.get(k, 0)
        }
        self._seen_counts = counts
        statuses = diagnostic_statuses(
            self._stats.take_window(now_s),
            self._stats,
            tracker,
            self._core.model,
            target_rate_hz=self._values['update_rate_hz'],
            input_age_s=tracker.input_age_s(now_s),
            stale_timeout_s=self._values['stale_input_timeout_s'],
            new_rejections=new,
            pose_topic=self._config.pose.topic,
        )
        self._diagnostics_pub.publish(diagnostic_array(statuses, self.get_clock().now().to_msg()))

    # --- services --------------------------------------------------------------------------
    def _on_reset_soil(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        self._core.model.reset()
        response.success = True
        response.message = 'soil reset to undisturbed, energies to zero'
        return response

    def _on_save_soil(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        path = self.soil_state_path()
        try:
            self._core.model.save_state(path)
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
            full = self._core.model.load_state(path)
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


def _wants_help(args: list[str]) -> bool:
    """Tell whether ``-h`` or ``--help`` is among the arguments that are not ROS arguments."""
    try:
        plain = remove_ros_args(args)
    except RuntimeError:
        # Invalid ROS arguments: rclpy.init reports them.
        return False
    return any(a in ('-h', '--help') for a in plain[1:])


def _ignore_signals() -> None:
    """Ignore further SIGINT and SIGTERM: the node is shutting down already."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)


class _FirstInterrupt:
    """A SIGINT handler that raises KeyboardInterrupt on the first signal only."""

    def __init__(self) -> None:
        self.seen = False

    def __call__(self, signum: int, frame: Any) -> None:
        """Raise KeyboardInterrupt the first time; later signals find the shutdown under way."""
        if not self.seen:
            self.seen = True
            raise KeyboardInterrupt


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
    if _wants_help(argv):
        print(USAGE)
        return 0
    # rclpy's handler (installed by init) shuts the context down and then calls this one:
    # a second SIGINT while the first one's KeyboardInterrupt unwinds raises nothing.
    previous = signal.signal(signal.SIGINT, _FirstInterrupt())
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
        _ignore_signals()
        rclpy.try_shutdown()
        return 0
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        _ignore_signals()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
