"""
Scripted Stryker: JointState and Odometry of the Stryker driving a circle.

A test helper and a small program. As a module it gives the circle's
kinematics, the input messages and the terrain model run directly on the same
inputs (the reference the node is checked against). As a program it is the
separate process that drives the node across a process boundary::

    python test/scripted_stryker.py --duration-s 4 --rate-hz 100

It publishes on the input topics of ``msg_config/topics.yaml``, stamped with its
node clock, and starts its clock (t = 0) once the node's subscriptions match.
Set the loopback environment first (``terrain_soil.ros.env``); tests pass theirs.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
import math
import sys
import time

from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import NDArray
import rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from terrain_soil.bridge import input_messages
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.results import StepResult
from terrain_soil.core.vehicle import wheel_states_from_vehicle, WheelStates
from terrain_soil.ros.message_types import MESSAGE_TYPES


@dataclass(frozen=True)
class CircleDrive:
    """
    A vehicle at constant speed on a circle to the left, starting at ``start``.

    Attributes
    ----------
    speed_m_s : float
        Forward speed of the base [m/s].
    radius_m : float
        Radius of the base's path [m].
    slip : float
        Drive slip of every wheel: spin = (1 + slip) x wheel speed / rolling radius [-].
    start_x_m, start_y_m, start_yaw_rad : float
        Pose at t = 0; away from the origin so that the pose is never all zero [m], [rad].

    """

    speed_m_s: float = 3.0
    radius_m: float = 30.0
    slip: float = 0.05
    start_x_m: float = 10.0
    start_y_m: float = 5.0
    start_yaw_rad: float = 0.2

    @property
    def yaw_rate_rad_s(self) -> float:
        """Yaw rate of the base [rad/s]."""
        return self.speed_m_s / self.radius_m

    def pose(self, t_s: float) -> tuple[float, float, float]:
        """Return the base pose at ``t_s`` in the world frame: x [m], y [m], yaw [rad]."""
        turned = self.yaw_rate_rad_s * t_s
        forward = self.radius_m * math.sin(turned)
        left = self.radius_m * (1.0 - math.cos(turned))
        c, s = math.cos(self.start_yaw_rad), math.sin(self.start_yaw_rad)
        return (
            self.start_x_m + c * forward - s * left,
            self.start_y_m + s * forward + c * left,
            self.start_yaw_rad + turned,
        )

    def spin_rad_s(self, params: TerrainParams) -> NDArray:
        """Spin rate of each wheel: its rolling speed on the circle plus the drive slip [rad/s]."""
        wheel_y_m = np.asarray(params['vehicle.wheel_y_m'], dtype=float)
        rolling_radius_m = params.tire_radius_m - params['vehicle.tire_deflection_m']
        return (
            (1.0 + self.slip)
            * (self.speed_m_s - self.yaw_rate_rad_s * wheel_y_m)
            / rolling_radius_m
        )

    def wheel_states(self, params: TerrainParams, t_s: float) -> WheelStates:
        """Return the model's wheel states at ``t_s``."""
        x_m, y_m, yaw_rad = self.pose(t_s)
        return wheel_states_from_vehicle(
            params,
            x_m=x_m,
            y_m=y_m,
            yaw_rad=yaw_rad,
            vx_m_s=self.speed_m_s,
            vy_m_s=0.0,
            yaw_rate_rad_s=self.yaw_rate_rad_s,
            spin_rad_s=self.spin_rad_s(params),
        )


def reference_run(
    params: TerrainParams, drive: CircleDrive, duration_s: float, dt_s: float = 0.01
) -> list[StepResult]:
    """Step the terrain model directly on the drive's inputs, every ``dt_s`` for ``duration_s``."""
    model = TerrainModel(params)
    steps = int(round(duration_s / dt_s))
    return [model.step(dt_s, drive.wheel_states(params, (k + 1) * dt_s)) for k in range(steps)]


# --- messages (the package's input builders with rclpy's classes) ----------------------------
def joint_state_msg(
    params: TerrainParams,
    spin_rad_s: Sequence[float],
    stamp_s: float,
    *,
    extra_joints: Sequence[str] = (),
) -> JointState:
    """Build a JointState of the spin joints of ``params`` plus zero-valued ``extra_joints``."""
    names = list(params['vehicle.spin_joint_names']) + list(extra_joints)
    velocity = np.concatenate((np.asarray(spin_rad_s, dtype=float), np.zeros(len(extra_joints))))
    return input_messages.joint_state_msg(
        MESSAGE_TYPES, stamp_s, names, np.zeros(len(names)), velocity
    )


def odometry_msg(
    pose: tuple[float, float, float] | None,
    twist: tuple[float, float, float],
    stamp_s: float,
    *,
    frame_id: str = 'odom',
) -> Odometry:
    """Build an Odometry with a planar pose (None: all-zero pose, twist-only) and body twist."""
    return input_messages.odometry_msg(MESSAGE_TYPES, stamp_s, pose, twist, frame_id=frame_id)


def drive_messages(
    params: TerrainParams, drive: CircleDrive, t_s: float, stamp_s: float
) -> tuple[JointState, Odometry]:
    """(JointState, Odometry) of the drive at drive time ``t_s``, stamped ``stamp_s``."""
    return (
        joint_state_msg(params, drive.spin_rad_s(params), stamp_s),
        odometry_msg(drive.pose(t_s), (drive.speed_m_s, 0.0, drive.yaw_rate_rad_s), stamp_s),
    )


# --- the program -------------------------------------------------------------------------
def main(argv: Sequence[str] | None = None) -> int:
    """Publish the circle drive at ``--rate-hz`` for ``--duration-s`` and exit 0 (1: no match)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rate-hz', type=float, default=100.0)
    parser.add_argument('--duration-s', type=float, default=4.0)
    parser.add_argument('--speed-m-s', type=float, default=3.0)
    parser.add_argument('--radius-m', type=float, default=30.0)
    parser.add_argument('--slip', type=float, default=0.05)
    parser.add_argument(
        '--wait-s',
        type=float,
        default=20.0,
        help="give up when the node's subscriptions do not match within this",
    )
    parser.add_argument('--params-file', default=None, help='vehicle parameters (schema defaults)')
    args = parser.parse_args(argv)

    params = (
        TerrainParams.from_yaml(args.params_file)
        if args.params_file
        else TerrainParams.from_mapping()
    )
    drive = CircleDrive(speed_m_s=args.speed_m_s, radius_m=args.radius_m, slip=args.slip)
    topics = load_topic_config()
    rclpy.init(args=['scripted_stryker'])
    node = rclpy.create_node('scripted_stryker')
    joints = node.create_publisher(JointState, topics.joint_states.topic, qos_profile_sensor_data)
    odom = node.create_publisher(Odometry, topics.odometry.topic, qos_profile_sensor_data)
    try:
        deadline = time.monotonic() + args.wait_s
        while joints.get_subscription_count() == 0 or odom.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                print('scripted_stryker: no subscriber matched', file=sys.stderr)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        clock = node.get_clock()
        start_s = clock.now().nanoseconds * 1e-9
        count = 0

        def publish() -> None:
            nonlocal count
            now_s = clock.now().nanoseconds * 1e-9
            joint_msg, odom_msg = drive_messages(params, drive, now_s - start_s, now_s)
            joints.publish(joint_msg)
            odom.publish(odom_msg)
            count += 1

        node.create_timer(1.0 / args.rate_hz, publish)
        print(f'scripted_stryker: start {start_s:.6f}', flush=True)
        while clock.now().nanoseconds * 1e-9 - start_s < args.duration_s:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f'scripted_stryker: done {count} messages', flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
