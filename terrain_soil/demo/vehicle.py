"""
The demo vehicle: a Stryker-like 8x8, a small UGV or an M113 that drives a scenario.

``terrain_soil_demo_vehicle [--vehicle stryker|ugv|m113] --scenario NAME`` runs a ROS 2
node that publishes ``/clock`` (100 Hz), ``sensor_msgs/JointState`` (the wheel spin
joints, or a tracked vehicle's sprocket joints) and
``nav_msgs/Odometry`` (50 Hz) as a simulator would, and subscribes to the terrain
node's per-wheel wrenches: their summed ``force_x`` works against the drive
force of a saturated speed controller, so soft soil and ruts slow the vehicle
down (closed loop; ``--open-loop`` ignores them). It owns the simulated clock:
the terrain node runs with ``use_sim_time``.

``terrain_soil_demo_vehicle --scenario NAME --write-bag DIR [--storage mcap|sqlite3]``
writes the same drive (kinematic, no soil feedback) straight to a rosbag2 for
``terrain-soil-eval`` and the tests, without rclpy.

The kinematics live in :mod:`terrain_soil.demo.scenarios`; this module is an adapter.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
import sys
from typing import Any

import numpy as np
from terrain_soil.bridge.input_messages import clock_msg, sample_input_msgs
from terrain_soil.bridge.topics import load_topic_config, TopicConfig
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.demo.convoy import CONVOY_GAP_M, convoy_plan
from terrain_soil.demo.scenarios import (
    get_scenario,
    run_scenario,
    ScenarioError,
    ScenarioRunner,
)
from terrain_soil.demo.vehicles import (
    DEFAULT_VEHICLE,
    get_vehicle,
    load_demo_params,
    print_list,
    vehicle_names,
)
from terrain_soil.ros.env import loopback_env_missing

__all__ = ['build_parser', 'main']

NODE_NAME = 'terrain_soil_demo_vehicle'


def build_parser() -> argparse.ArgumentParser:
    """Build the command-line parser (ROS arguments after ``--ros-args`` are left to rclpy)."""
    p = argparse.ArgumentParser(
        prog='terrain_soil_demo_vehicle',
        description='A demo vehicle (Stryker-like 8x8, small skid-steer UGV or tracked M113): '
        'publishes /clock, JointState and Odometry for a scenario (closed loop on the terrain '
        "node's wheel wrenches), or writes the scenario to a bag.",
    )
    p.add_argument(
        '--vehicle',
        default=DEFAULT_VEHICLE,
        help=f'demo vehicle, one of {", ".join(vehicle_names())}: its parameters file and '
        f'default scenario (default {DEFAULT_VEHICLE}; --list shows them)',
    )
    p.add_argument(
        '--scenario',
        default=None,
        help="scenario name (default: the vehicle's; --list shows all)",
    )
    p.add_argument(
        '--list', action='store_true', help='list the vehicles and the scenarios and exit'
    )
    p.add_argument(
        '--params',
        type=Path,
        default=None,
        help="parameters file of the vehicle (default: the --vehicle's, in config/)",
    )
    p.add_argument(
        '--rate-hz',
        type=float,
        default=50.0,
        help='rate of the clock, JointState and Odometry [Hz]',
    )
    p.add_argument(
        '--clock-rate-hz',
        type=float,
        default=100.0,
        help='rate of /clock and of the vehicle dynamics in the live run; a multiple of '
        "--rate-hz, and at least the node's update_rate_hz so that every node tick "
        'sees its own clock step [Hz]',
    )
    p.add_argument(
        '--duration-s',
        type=float,
        default=None,
        help='stop after this much simulated time even if the scenario goes on [s]',
    )
    p.add_argument(
        '--write-bag',
        type=Path,
        default=None,
        metavar='DIR',
        help='write the scenario to this rosbag2 folder instead of publishing',
    )
    p.add_argument(
        '--storage', choices=('mcap', 'sqlite3'), default='mcap', help='storage of --write-bag'
    )
    p.add_argument(
        '--open-loop',
        action='store_true',
        help="ignore the terrain node's wrenches (drive the planned speed)",
    )
    p.add_argument(
        '--real-time-factor',
        type=float,
        default=1.0,
        help='simulated seconds per wall second of the live run [-]',
    )
    p.add_argument(
        '--convoy',
        type=int,
        default=0,
        metavar='N',
        help='drive N vehicles (lead, v2, ...) --convoy-gap-m apart on the scenario, on '
        '/<name>/joint_states and /<name>/odom (the node runs them with vehicles.names); '
        '0 is one vehicle on the plain topics',
    )
    p.add_argument(
        '--convoy-gap-m',
        type=float,
        default=CONVOY_GAP_M,
        help='path distance between the vehicles of --convoy [m]',
    )
    p.add_argument(
        '--start-delay-s',
        type=float,
        default=1.0,
        help='wall time to stand still once the terrain node is seen (up to 30 s of '
        'waiting for it), so that it matches every topic before the drive [s]',
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the demo vehicle; 0 on success, 2 for bad options."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if '--ros-args' in argv:
        cut = argv.index('--ros-args')
        argv, ros_args = argv[:cut], argv[cut:]
    args = build_parser().parse_args(argv)
    if args.list:
        print_list()
        return 0
    try:
        vehicle = get_vehicle(args.vehicle)
        params = load_demo_params(args.params or vehicle.params_path)
        scenario = get_scenario(args.scenario or vehicle.scenario)
        if not (
            args.rate_hz > 0.0
            and args.real_time_factor > 0.0
            and args.clock_rate_hz >= args.rate_hz
        ):
            raise ScenarioError(
                '--rate-hz and --real-time-factor must be positive and '
                '--clock-rate-hz at least --rate-hz'
            )
        if args.convoy:
            if args.write_bag is not None:
                raise ScenarioError('--write-bag writes one vehicle; leave out --convoy')
            convoy_plan(scenario, args.convoy, gap_m=args.convoy_gap_m)
    except (ParamError, ScenarioError) as err:
        print(f'terrain_soil_demo_vehicle: error: {err}', file=sys.stderr)
        return 2
    if args.write_bag is not None:
        return _write_bag(args, params, scenario)
    return _run_live(args, params, scenario, ros_args)


def _write_bag(args: argparse.Namespace, params: TerrainParams, scenario: Any) -> int:
    # Only this path needs rosbags; the live path needs rclpy only.
    from terrain_soil.bag.errors import BagEvalError
    from terrain_soil.bag.writer import write_input_bag

    if args.write_bag.exists():
        print(
            f'terrain_soil_demo_vehicle: error: {args.write_bag} exists; choose a new folder',
            file=sys.stderr,
        )
        return 2
    try:
        write_input_bag(
            args.write_bag,
            run_scenario(scenario, params, rate_hz=args.rate_hz, duration_s=args.duration_s),
            params,
            storage=args.storage,
        )
    except BagEvalError as err:
        print(f'terrain_soil_demo_vehicle: error: {err}', file=sys.stderr)
        return 2
    print(f'wrote scenario {scenario.name} ({args.storage}) to {args.write_bag}')
    return 0


def _run_live(
    args: argparse.Namespace, params: TerrainParams, scenario: Any, ros_args: list[str]
) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    missing = loopback_env_missing()
    if missing:
        print(
            f'terrain_soil_demo_vehicle: warning: {missing} not set; DDS traffic may leave '
            'this machine (see terrain_soil.ros.env)',
            file=sys.stderr,
        )
    rclpy.init(args=['terrain_soil_demo_vehicle', *ros_args])
    node = None
    try:
        node = _DemoVehicle(params, scenario, args)
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


@dataclass
class _Lane:
    """One driven vehicle: its topics, runner, input publishers and latest soil forces."""

    topics: TopicConfig
    runner: ScenarioRunner
    pub_joint: Any
    pub_odom: Any
    force_x_n: np.ndarray

    def on_wrench(self, index: int, msg: Any) -> None:
        """Keep a wheel's longitudinal soil force (the feedback of the closed loop) [N]."""
        self.force_x_n[index] = msg.wrench.force.x


def _make_node_class() -> type:
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from terrain_soil.ros.message_types import MESSAGE_TYPES
    from terrain_soil.ros.qos import qos_profile

    class DemoVehicle(Node):
        """Publishes the scenario's clock, joints and odometry; reads the wheel wrenches."""

        def __init__(self, params: TerrainParams, scenario: Any, args: argparse.Namespace) -> None:
            super().__init__(NODE_NAME)
            topics = load_topic_config()
            self._topics = topics
            self._types = MESSAGE_TYPES
            reliable = qos_profile(topics.wheel_snapshot.qos)
            self.done = False
            self._dt_s = 1.0 / args.clock_rate_hz
            self._publish_every = max(1, int(round(args.clock_rate_hz / args.rate_hz)))
            self._tick = 0
            self._closed_loop = not args.open_loop
            self._duration_s = args.duration_s
            self._joints = list(params['vehicle.spin_joint_names'])
            self._steer_joints = list(params['vehicle.steer_joint_names'])
            self._hold_ticks = int(round(0.5 * args.clock_rate_hz))
            self._start_ticks = int(
                round(args.start_delay_s * args.clock_rate_hz * args.real_time_factor)
            )
            self._pub_clock = self.create_publisher(Clock, '/clock', reliable)
            members = (
                convoy_plan(scenario, args.convoy, gap_m=args.convoy_gap_m)
                if args.convoy
                else [None]
            )
            #: One per vehicle: the single one on the plain topics, or each of a convoy.
            self._lanes = [self._make_lane(params, scenario, m) for m in members]
            self._runner = self._lanes[0].runner
            self._first_wrench_topic = self._lanes[0].topics.wheel_wrench.name(
                wheel=params.wheel_names[0]
            )
            self._wait_ticks = int(round(30.0 * args.clock_rate_hz * args.real_time_factor))
            self.create_timer(self._dt_s / args.real_time_factor, self._on_tick)
            self.get_logger().info(
                f'scenario {scenario.name}: {scenario.description} '
                f'({"closed loop" if self._closed_loop else "open loop"}'
                f'{f", convoy of {len(members)}" if args.convoy else ""})'
            )

        def _make_lane(self, params: TerrainParams, scenario: Any, member: Any) -> _Lane:
            """Make one vehicle's runner, publishers and wrench subscriptions."""
            topics = self._topics.for_vehicle('' if member is None else member.name)
            reliable = qos_profile(topics.wheel_snapshot.qos)
            lane = _Lane(
                topics=topics,
                runner=ScenarioRunner(
                    scenario if member is None else member.scenario,
                    params,
                    start_pose=(0.0, 0.0, 0.0) if member is None else member.start_pose,
                ),
                pub_joint=self.create_publisher(JointState, topics.joint_states.topic, reliable),
                pub_odom=self.create_publisher(Odometry, topics.odometry.topic, reliable),
                force_x_n=np.zeros(len(params.wheel_names)),
            )
            for k, wheel in enumerate(params.wheel_names):
                self.create_subscription(
                    WrenchStamped,
                    topics.wheel_wrench.name(wheel=wheel),
                    lambda msg, k=k, lane=lane: lane.on_wrench(k, msg),
                    qos_profile(topics.wheel_wrench.qos),
                )
            return lane

        def _node_seen(self) -> bool:
            """Tell whether the terrain node publishes wrenches and subscribes to joint states."""
            return self.count_publishers(self._first_wrench_topic) > 0 and all(
                lane.pub_joint.get_subscription_count() > 0 for lane in self._lanes
            )

        def _publish(self, lane: _Lane, sample: Any, due: bool) -> None:
            if due:
                joints, odom = sample_input_msgs(
                    self._types, sample, self._joints, world_frame=lane.topics.world_frame,
                    steer_joint_names=self._steer_joints,
                )
                lane.pub_joint.publish(joints)
                lane.pub_odom.publish(odom)

        def _on_tick(self) -> None:
            if self.done:
                return
            if self._start_ticks > 0:
                # Stand still at t = start until the terrain node is seen, then a little longer
                # so that it has matched every topic (messages before that are lost).
                if self._node_seen() or self._wait_ticks <= 0:
                    self._start_ticks -= 1
                else:
                    self._wait_ticks -= 1
                self._pub_clock.publish(clock_msg(self._types, self._runner.start_time_s))
                return
            if all(lane.runner.finished for lane in self._lanes):
                self._hold_ticks -= 1
            runner = self._runner
            elapsed = runner.sample().time_s - runner.start_time_s
            if self._hold_ticks < 0 or (
                self._duration_s is not None and elapsed >= self._duration_s
            ):
                self.done = True
                return
            self._tick += 1
            due = self._tick % self._publish_every == 0
            for lane in self._lanes:
                force = float(lane.force_x_n.sum()) if self._closed_loop else None
                self._publish(lane, lane.runner.advance(self._dt_s, soil_force_x_n=force), due)
            # Inputs go out before the clock, so the node's tick at this time already has them.
            self._pub_clock.publish(clock_msg(self._types, runner.sample().time_s))

    return DemoVehicle


def _DemoVehicle(params: TerrainParams, scenario: Any, args: argparse.Namespace) -> Any:
    """Build the rclpy node (its class needs rclpy, imported only on the live path)."""
    return _make_node_class()(params, scenario, args)


if __name__ == '__main__':
    sys.exit(main())
