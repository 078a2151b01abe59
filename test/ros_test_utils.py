"""
Helpers of the node tests: spinning with deadlines, output collection, node processes.

Every wait has a deadline, so a hang fails a test instead of blocking the run.
Import this module only after ``conftest`` set the loopback environment.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, IO

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from scripted_stryker import CircleDrive, drive_messages, odometry_msg
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray, String
from terrain_soil.bridge.input_messages import pose_stamped_msg
from terrain_soil.bridge.messages import decode_vehicle_totals, decode_wheel_snapshot
from terrain_soil.bridge.topics import load_topic_config, TopicConfig
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.results import VEHICLE_FIELDS, WHEEL_FIELDS
from terrain_soil.ros.message_types import MESSAGE_TYPES

REPO = Path(__file__).resolve().parents[1]
#: The console script of the pip (editable) install, next to the test interpreter.
NODE_EXECUTABLE = Path(sys.executable).parent / 'terrain_soil_node'
PARAMS_FILE = REPO / 'config' / 'stryker_cl.yaml'
SCRIPTED_STRYKER = Path(__file__).resolve().parent / 'scripted_stryker.py'


def spin_until(
    executor: Executor, predicate: Callable[[], bool], timeout_s: float, what: str = 'condition'
) -> None:
    """Spin ``executor`` until ``predicate()`` holds; AssertionError after ``timeout_s`` [s]."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out after {timeout_s:g} s waiting for {what}')
        executor.spin_once(timeout_sec=0.01)


def spin_for(executor: Executor, duration_s: float) -> None:
    """Spin ``executor`` for ``duration_s`` of wall time [s]."""
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.005)


@dataclass
class Snapshot:
    """One all-wheel snapshot as arrays: model time [s] and the (wheels, fields) table."""

    received_s: float
    time_s: float
    table: np.ndarray

    def field(self, name: str) -> np.ndarray:
        """One field of every wheel."""
        return self.table[:, WHEEL_FIELDS.index(name)]


@dataclass
class Outputs:
    """Everything the node published that a :class:`OutputCollector` saw."""

    snapshots: list[Snapshot] = field(default_factory=list)
    totals: list[np.ndarray] = field(default_factory=list)
    wrenches: dict[str, list[WrenchStamped]] = field(default_factory=dict)
    diagnostics: list[DiagnosticArray] = field(default_factory=list)
    maps: list[PointCloud2] = field(default_factory=list)
    layout: list[str] = field(default_factory=list)

    def clear(self) -> None:
        """Forget what was collected so far."""
        for name in ('snapshots', 'totals', 'diagnostics', 'maps'):
            getattr(self, name).clear()
        for msgs in self.wrenches.values():
            msgs.clear()

    def total(self, name: str) -> np.ndarray:
        """One vehicle-totals field of every collected message."""
        return np.array([row[VEHICLE_FIELDS.index(name)] for row in self.totals])

    def diagnostic(self, name_suffix: str) -> tuple[int, str, dict[str, str]] | None:
        """(level, message, values) of the newest diagnostics entry whose name ends so."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.endswith(name_suffix):
                    return (
                        status.level[0] if isinstance(status.level, bytes) else int(status.level),
                        status.message,
                        {kv.key: kv.value for kv in status.values},
                    )
        return None


class OutputCollector:
    """Subscribes to every output of the node on ``node`` and keeps them in :attr:`out`."""

    def __init__(
        self, node: Node, wheel_names: Sequence[str], topics: TopicConfig | None = None
    ) -> None:
        config = topics or load_topic_config()
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.out = Outputs()
        self._subs = [
            node.create_subscription(
                Float64MultiArray, config.wheel_snapshot.topic, self._on_snapshot, reliable
            ),
            node.create_subscription(
                Float64MultiArray,
                config.vehicle_totals.topic,
                lambda m: self.out.totals.append(decode_vehicle_totals(m)[1]),
                reliable,
            ),
            node.create_subscription(
                DiagnosticArray, config.diagnostics.topic, self.out.diagnostics.append, reliable
            ),
            node.create_subscription(
                PointCloud2, config.soil_map.topic, self.out.maps.append, reliable
            ),
            node.create_subscription(
                String, config.layout.topic, lambda m: self.out.layout.append(m.data), latched
            ),
        ]
        for wheel in wheel_names:
            self.out.wrenches[wheel] = []
            self._subs.append(
                node.create_subscription(
                    WrenchStamped,
                    config.wheel_wrench.name(wheel=wheel),
                    self.out.wrenches[wheel].append,
                    reliable,
                )
            )

    def _on_snapshot(self, msg: Float64MultiArray) -> None:
        time_s, table = decode_wheel_snapshot(msg)
        self.out.snapshots.append(Snapshot(time.monotonic(), time_s, table))


def call_service(executor: Executor, client: Any, request: Any, timeout_s: float = 10.0) -> Any:
    """Call a service through ``client``; spin until the response (or fail after the timeout)."""
    assert client.wait_for_service(timeout_sec=timeout_s), (
        f'service {client.srv_name} not available'
    )
    future = client.call_async(request)
    spin_until(executor, future.done, timeout_s, f'response of {client.srv_name}')
    return future.result()


def trigger(executor: Executor, tester: Node, service: str) -> Any:
    """Call one of the node's std_srvs/Trigger services from the ``tester`` node."""
    from std_srvs.srv import Trigger

    client = tester.create_client(Trigger, f'/terrain_soil/{service}')
    try:
        return call_service(executor, client, Trigger.Request())
    finally:
        tester.destroy_client(client)


@dataclass
class RosProcess:
    """
    A ROS process of a test.

    Its output goes to temporary files (an unread pipe could block it).
    """

    popen: subprocess.Popen[str]
    stdout_file: IO[str]
    stderr_file: IO[str]

    @property
    def alive(self) -> bool:
        """Return True while the process runs."""
        return self.popen.poll() is None

    def output(self) -> tuple[str, str]:
        """Return what the process has written so far (stdout, stderr)."""
        texts = []
        for stream in (self.stdout_file, self.stderr_file):
            stream.seek(0)
            texts.append(stream.read())
            stream.seek(0, 2)
        return texts[0], texts[1]

    def wait(self, timeout_s: float) -> int:
        """Wait for the exit code; TimeoutExpired (after killing it) past ``timeout_s`` [s]."""
        try:
            return self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait(timeout=timeout_s)
            raise

    def stop(self, timeout_s: float = 10.0) -> tuple[str, str]:
        """Interrupt the process like Ctrl-C, kill it after ``timeout_s``; return its output."""
        if self.alive:
            self.popen.send_signal(signal.SIGINT)
        try:
            self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait(timeout=timeout_s)
        out = self.output()
        self.stdout_file.close()
        self.stderr_file.close()
        return out


def node_command(*parameters: str, params_file: Path = PARAMS_FILE) -> list[str]:
    """Return the node's command line: its console script, a parameters file, ``-p`` each."""
    args = [str(NODE_EXECUTABLE), '--ros-args', '--params-file', str(params_file)]
    for parameter in parameters:
        args += ['-p', parameter]
    return args


def start_process(args: Sequence[str], env: Mapping[str, str]) -> RosProcess:
    """Start a ROS process in the repository folder."""
    out, err = tempfile.TemporaryFile('w+'), tempfile.TemporaryFile('w+')
    popen = subprocess.Popen(
        [str(a) for a in args], env=dict(env), stdout=out, stderr=err, text=True, cwd=REPO
    )
    return RosProcess(popen, out, err)


def fresh_context(args: Sequence[str] | None = None) -> Any:
    """Initialise an rclpy context with optional command-line arguments and return it."""
    from rclpy.context import Context

    context = Context()
    rclpy.init(args=list(args) if args is not None else None, context=context)
    return context


class Vehicle:
    """
    Publishes the inputs of the node from a test node: the circle drive, or any message.

    Parameters
    ----------
    node : rclpy.node.Node
        The test's node.
    params : TerrainParams
        Vehicle parameters (joint names, wheel positions).
    drive : CircleDrive, optional
        Kinematics; the Stryker at 3 m/s on a 30 m circle by default.
    pose_topic : str, optional
        Also publish the drive's pose as PoseStamped here, shifted by ``pose_offset_xy``.
    pose_offset_xy : tuple of float
        Offset of the PoseStamped pose from the odometry pose, e.g. a UTM origin [m].

    """

    def __init__(
        self,
        node: Node,
        params: TerrainParams,
        drive: CircleDrive | None = None,
        pose_topic: str = '',
        pose_offset_xy: tuple[float, float] = (0.0, 0.0),
        topics: TopicConfig | None = None,
    ) -> None:
        topics = topics or load_topic_config()
        self.node = node
        self.params = params
        self.drive = drive or CircleDrive()
        self.joints = node.create_publisher(
            JointState, topics.joint_states.topic, qos_profile_sensor_data
        )
        self.odom = node.create_publisher(Odometry, topics.odometry.topic, qos_profile_sensor_data)
        self.pose = (
            node.create_publisher(PoseStamped, pose_topic, qos_profile_sensor_data)
            if pose_topic
            else None
        )
        self.pose_offset_xy = pose_offset_xy
        self.clock = node.create_publisher(Clock, '/clock', 10)
        self.start_s: float | None = None
        self.last_stamp_s = 0.0

    def now_s(self) -> float:
        """Return the test node's clock [s]."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def matched(self) -> bool:
        """Return True once the node under test subscribes to the inputs."""
        return self.joints.get_subscription_count() > 0 and self.odom.get_subscription_count() > 0

    def publish(self, stamp_s: float | None = None, *, twist_only: bool = False) -> None:
        """Publish JointState and Odometry of the drive at ``stamp_s`` (default: now)."""
        stamp_s = self.now_s() if stamp_s is None else stamp_s
        if self.start_s is None:
            self.start_s = stamp_s
        t_s = stamp_s - self.start_s
        joint_msg, odom_msg = drive_messages(self.params, self.drive, t_s, stamp_s)
        if twist_only:
            odom_msg = odometry_msg(
                None, (self.drive.speed_m_s, 0.0, self.drive.yaw_rate_rad_s), stamp_s
            )
        self.joints.publish(joint_msg)
        self.odom.publish(odom_msg)
        if self.pose is not None:
            x_m, y_m, yaw_rad = self.drive.pose(t_s)
            self.pose.publish(
                pose_stamped_msg(
                    MESSAGE_TYPES,
                    stamp_s,
                    (x_m + self.pose_offset_xy[0], y_m + self.pose_offset_xy[1], yaw_rad),
                    'odom',
                )
            )
        self.last_stamp_s = stamp_s

    def drive_for(
        self, executor: Executor, duration_s: float, period_s: float = 0.01, **kwargs: Any
    ) -> None:
        """Publish every ``period_s`` for ``duration_s`` of wall time while spinning [s]."""
        spin_until(executor, self.matched, 10.0, "the node's input subscriptions")
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            self.publish(**kwargs)
            spin_for(executor, period_s)

    def publish_clock(self, time_ns: int) -> None:
        """Publish a simulated time on /clock [ns]."""
        self.clock.publish(Clock(clock=Time(sec=time_ns // 10**9, nanosec=time_ns % 10**9)))
