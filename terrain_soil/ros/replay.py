"""
Replay a recorded bag into a running terrain node, and record what the node sends back.

An adapter between rosbags and rclpy, with no physics: :func:`replay_bag`
publishes every message of a bag's input topics as the recorded CDR bytes, at
its receive time, together with a ``/clock`` in bag time (what ``ros2 bag
play --clock`` does), so that a node with ``use_sim_time`` steps on the bag's
clock exactly as :mod:`terrain_soil.bag.evaluate` does offline.
:class:`OutputRecorder` subscribes to the node's output topics as raw bytes
and writes them with :class:`terrain_soil.bag.evaluate.OutputBagWriter`.

This module imports both rclpy and (through :mod:`terrain_soil.bag.evaluate`)
rosbags; the loopback DDS environment (:mod:`terrain_soil.ros.env`) must be
set before it is imported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import importlib
from pathlib import Path
import threading
import time
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from terrain_soil.bag.errors import BagEvalError
from terrain_soil.bag.reader import bag_topics, iter_messages, select_topics
from terrain_soil.bag.writer import OutputBagWriter, VehicleOutputs
from terrain_soil.bridge.topics import load_topic_config, QosSpec
from terrain_soil.core.params import TerrainParams
from terrain_soil.ros.env import loopback_env_missing
from terrain_soil.ros.qos import qos_profile

__all__ = [
    'OutputRecorder',
    'ReplayError',
    'SimTimeSidecar',
    'message_class',
    'replay_bag',
    'wait_for_subscribers',
]

# Replaying and recording keep every message: reliable, with a deep queue.
_RELIABLE_DEEP = qos_profile(QosSpec('reliable', 'keep_last', 1000, 'volatile'))
_LATCHED = qos_profile(QosSpec('reliable', 'keep_last', 1, 'transient_local'))


class ReplayError(RuntimeError):
    """The replay could not start (no subscriber, unknown message type)."""


class SimTimeSidecar:
    """
    A node on ``use_sim_time`` in a context of its own, spun by a background thread.

    What the replay and the demo run beside the terrain node to publish and record.
    Set the loopback DDS environment (:mod:`terrain_soil.ros.env`) first.

    Parameters
    ----------
    name : str
        Node name.

    """

    def __init__(self, name: str) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(
            name,
            context=self.context,
            parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, True)],
        )
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)

    def start(self) -> None:
        """Start spinning (after the subscriptions are made)."""
        self._thread.start()

    def wait_for_publisher(self, topic: str, timeout_s: float) -> bool:
        """Wait until someone publishes ``topic``; False after ``timeout_s`` of wall time."""
        deadline = time.monotonic() + timeout_s
        while self.node.count_publishers(topic) == 0:
            if time.monotonic() > deadline:
                return False
            time.sleep(0.05)
        return True

    def stop_spinning(self) -> None:
        """Stop the executor (the node stays, e.g. to write what it recorded)."""
        self._executor.shutdown(timeout_sec=2.0)
        # The spin thread must be gone before the node and the context it waits on.
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def close(self) -> None:
        """Stop spinning, destroy the node and shut the context down (idempotent)."""
        if not self.context.ok():
            return
        self.stop_spinning()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def message_class(msgtype: str) -> type:
    """
    Import the rclpy message class of a type name such as ``sensor_msgs/msg/JointState``.

    Raises
    ------
    ReplayError
        When the Python package of the type is not installed.

    """
    package, _, name = msgtype.rpartition('/')
    try:
        return getattr(importlib.import_module(package.replace('/', '.')), name)
    except (ImportError, AttributeError) as err:
        raise ReplayError(f'message type {msgtype} is not installed for rclpy') from err


def wait_for_subscribers(publishers: Sequence[Any], timeout_s: float) -> None:
    """
    Block until every publisher has a subscriber, at most ``timeout_s`` of wall time.

    Raises
    ------
    ReplayError
        Naming the topics nobody subscribed to.

    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(p.get_subscription_count() > 0 for p in publishers):
            return
        time.sleep(0.05)
    missing = [p.topic_name for p in publishers if p.get_subscription_count() == 0]
    raise ReplayError(f'no subscriber on {", ".join(missing)} after {timeout_s:g} s')


def replay_bag(
    node: Node,
    bag: str | Path,
    topics: Sequence[str],
    *,
    rate_factor: float = 1.0,
    clock_rate_hz: float = 200.0,
    wait_s: float = 20.0,
    preroll_s: float = 1.0,
) -> int:
    """
    Publish a bag's messages on ``topics`` and ``/clock`` at the recorded pace.

    Parameters
    ----------
    node : rclpy.node.Node
        Node that owns the publishers (it need not be spun: publishing needs no executor).
    bag : str or Path
        rosbag2 folder.
    topics : sequence of str
        Input topics to publish (their type comes from the bag).
    rate_factor : float, default 1.0
        Bag seconds per wall second [-].
    clock_rate_hz : float, default 200.0
        ``/clock`` messages per bag second, besides one at every message [Hz].
    wait_s : float, default 20.0
        Wall time to wait for subscribers on every topic [s].
    preroll_s : float, default 1.0
        Wall time the clock stands at the first message's time before the replay, so that
        the receiving node has a clock [s].

    Returns
    -------
    int
        Number of messages published (without ``/clock``).

    """
    events = list(iter_messages(bag, topics))
    if not events:
        raise ReplayError(f'{bag} has no messages on {", ".join(topics)}')
    publishers = {}
    for topic, msgtype, _, _ in events:
        if topic not in publishers:
            publishers[topic] = node.create_publisher(
                message_class(msgtype), topic, _RELIABLE_DEEP
            )
    clock_pub = node.create_publisher(Clock, '/clock', _RELIABLE_DEEP)
    wait_for_subscribers([*publishers.values(), clock_pub], wait_s)
    start_ns, end_ns = events[0][2], events[-1][2]
    clock_step_ns = int(round(1e9 / clock_rate_hz))

    def clock(t_ns: int) -> Clock:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = int(sec), int(nsec)
        return msg

    stand_until = time.monotonic() + preroll_s
    while time.monotonic() < stand_until:
        clock_pub.publish(clock(start_ns))
        time.sleep(0.05)
    wall0 = time.monotonic()
    next_clock_ns = start_ns
    sent = 0
    k = 0
    while k < len(events) or next_clock_ns <= end_ns:
        t_msg = events[k][2] if k < len(events) else None
        t_event = next_clock_ns if t_msg is None else min(t_msg, next_clock_ns)
        if t_event > end_ns and t_msg is None:
            break
        delay = wall0 + (t_event - start_ns) * 1e-9 / rate_factor - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)
        # Messages at a time go out before the clock reaches it, as the node would receive them.
        while k < len(events) and events[k][2] <= t_event:
            topic, _, _, raw = events[k]
            publishers[topic].publish(raw)
            sent += 1
            k += 1
        clock_pub.publish(clock(t_event))
        if t_event >= next_clock_ns:
            next_clock_ns += clock_step_ns
    clock_pub.publish(clock(end_ns))
    return sent


@dataclass
class OutputRecorder:
    """
    Record a terrain node's output topics as raw messages, stamped with the node's (sim) clock.

    Parameters
    ----------
    node : rclpy.node.Node
        Node for the subscriptions; give it ``use_sim_time`` to stamp in simulated time.
    params : TerrainParams
        Wheel names (the wrench topics).
    record_poses : bool, default False
        Also keep the vehicle's odometry positions in :attr:`poses`
        (``(stamp_ns, x_m, y_m)``), e.g. for the rut map's path, and every vehicle's
        odometry in :attr:`odometry`.
    vehicles : tuple of str, default ('',)
        The vehicles whose outputs to record (``vehicles.names``; every one of the
        kind of ``params``); ``''`` is the one unnamed vehicle. :attr:`configs` holds
        each one's topics, :attr:`poses` the first one's.

    """

    node: Node
    params: TerrainParams
    record_poses: bool = False
    vehicles: tuple[str, ...] = ('',)
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)
    poses: list[tuple[int, float, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        base = load_topic_config()
        #: Each vehicle's topics.
        self.configs = {name: base.for_vehicle(name) for name in self.vehicles}
        #: Per vehicle ``(stamp [ns], x [m], y [m], forward speed [m/s])`` of its odometry.
        self.odometry: dict[str, list[tuple[int, float, float, float]]] = {
            name: [] for name in self.vehicles
        }
        self.topics: dict[str, str] = {}
        layouts = set()
        for cfg in self.configs.values():
            self.topics.update(
                {s.topic: s.msg_type for s in (cfg.wheel_snapshot, cfg.vehicle_totals, cfg.layout)}
            )
            layouts.add(cfg.layout.topic)
            for wheel in self.params.wheel_names:
                self.topics[cfg.wheel_wrench.name(wheel=wheel)] = cfg.wheel_wrench.msg_type
        self.topics[base.soil_map.topic] = base.soil_map.msg_type
        self._lock = threading.Lock()
        for topic, msgtype in self.topics.items():
            self.messages[topic] = []
            qos = _LATCHED if topic in layouts else _RELIABLE_DEEP
            self.node.create_subscription(
                message_class(msgtype),
                topic,
                lambda raw, topic=topic: self._on_message(topic, raw),
                qos,
                raw=True,
            )
        if self.record_poses:
            for name, cfg in self.configs.items():
                self.node.create_subscription(
                    message_class(cfg.odometry.msg_type),
                    cfg.odometry.topic,
                    lambda msg, name=name: self._on_odometry(name, msg),
                    _RELIABLE_DEEP,
                )

    def _on_odometry(self, name: str, msg: Any) -> None:
        stamp = msg.header.stamp
        t_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        x_m, y_m = msg.pose.pose.position.x, msg.pose.pose.position.y
        with self._lock:
            self.odometry[name].append((t_ns, x_m, y_m, msg.twist.twist.linear.x))
            if name == self.vehicles[0]:
                self.poses.append((t_ns, x_m, y_m))

    def _on_message(self, topic: str, raw: bytes) -> None:
        with self._lock:
            self.messages[topic].append((self.node.get_clock().now().nanoseconds, bytes(raw)))

    def count(self, topic: str) -> int:
        """Messages received so far on ``topic``."""
        with self._lock:
            return len(self.messages[topic])

    def write_bag(self, path: str | Path) -> Path:
        """Write everything received as an output bag (same writer as terrain-soil-eval)."""
        wheels = tuple(self.params.wheel_names)
        fleet = [VehicleOutputs(cfg, wheels) for cfg in self.configs.values()]
        writer = OutputBagWriter(path, self.params, vehicles=fleet if self.vehicles[0] else None)
        try:
            with self._lock:
                # Stable by time only: messages of one stamp keep their arrival order.
                items = sorted(
                    ((t, topic, raw) for topic, msgs in self.messages.items() for t, raw in msgs),
                    key=lambda item: item[0],
                )
            for t_ns, topic, raw in items:
                writer.write_raw(topic, t_ns, raw)
            writer.close()
        except BaseException:
            writer.abort()
            raise
        return Path(path)


def build_parser() -> Any:
    """Build the ``python -m terrain_soil.ros.replay`` argument parser."""
    import argparse

    p = argparse.ArgumentParser(
        prog='python -m terrain_soil.ros.replay',
        description="Replay a bag's input topics with /clock into a running terrain_soil node "
        '(use_sim_time) and record its outputs into an output bag.',
    )
    p.add_argument('bag', type=Path, help='rosbag2 folder with the inputs')
    p.add_argument('--params', type=Path, required=True, help="the node's parameters file")
    p.add_argument('--record', type=Path, required=True, help='output bag folder to write')
    p.add_argument(
        '--rate-factor', type=float, default=1.0, help='bag seconds per wall second [-]'
    )
    p.add_argument('--joint-topic', default=None, help='JointState topic of the bag')
    p.add_argument('--odom-topic', default=None, help='Odometry topic of the bag')
    p.add_argument('--pose-topic', default=None, help='PoseStamped topic of the bag')
    p.add_argument(
        '--wait-s', type=float, default=30.0, help='wall time to wait for the node to come up [s]'
    )
    p.add_argument(
        '--settle-s',
        type=float,
        default=1.0,
        help='wall time to keep recording after the last message [s]',
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Replay and record; 0 on success, 2 when the bag or the node is not usable."""
    import sys

    args = build_parser().parse_args(argv)
    missing = loopback_env_missing()
    if missing:
        print(
            f'replay: error: {missing} not set; set the loopback DDS environment first '
            '(terrain_soil.ros.env)',
            file=sys.stderr,
        )
        return 2
    try:
        params = TerrainParams.from_yaml(args.params)
        selection = select_topics(
            bag_topics(args.bag),
            joint_topic=args.joint_topic,
            odom_topic=args.odom_topic,
            pose_topic=args.pose_topic,
        )
    except (BagEvalError, ValueError) as err:
        print(f'replay: error: {err}', file=sys.stderr)
        return 2
    topics = [t for t in (selection.joint_topic, selection.odom_topic, selection.pose_topic) if t]
    sidecar = SimTimeSidecar('terrain_soil_replay')
    try:
        recorder = OutputRecorder(sidecar.node, params)
        sidecar.start()
        snapshot_topic = load_topic_config().wheel_snapshot.topic
        if not sidecar.wait_for_publisher(snapshot_topic, args.wait_s):
            raise ReplayError(f'no node publishes {snapshot_topic} after {args.wait_s:g} s')
        sent = replay_bag(
            sidecar.node, args.bag, topics, rate_factor=args.rate_factor, wait_s=args.wait_s
        )
        time.sleep(args.settle_s)
        sidecar.stop_spinning()
        recorder.write_bag(args.record)
    except ReplayError as err:
        print(f'replay: error: {err}', file=sys.stderr)
        return 2
    finally:
        sidecar.close()
    print(
        f'replayed {sent} messages of {args.bag}; recorded '
        f'{recorder.count(snapshot_topic)} snapshots into {args.record}'
    )
    return 0


if __name__ == '__main__':
    import sys

    sys.exit(main())
