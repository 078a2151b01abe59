"""The rosbags typestore of ROS 2 Jazzy and its message classes as a MessageTypes namespace."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.store import Typestore
from terrain_soil.bridge.messages import MessageTypes

__all__ = ['jazzy_typestore', 'message_types']


def jazzy_typestore() -> Typestore:
    """Return the rosbags typestore of ROS 2 Jazzy's standard messages."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_types(typestore: Typestore) -> MessageTypes:
    """Build the :data:`~terrain_soil.bridge.messages.MessageTypes` namespace of a typestore."""
    t = typestore.types
    return SimpleNamespace(
        Header=t['std_msgs/msg/Header'],
        Time=t['builtin_interfaces/msg/Time'],
        Vector3=t['geometry_msgs/msg/Vector3'],
        Wrench=t['geometry_msgs/msg/Wrench'],
        WrenchStamped=t['geometry_msgs/msg/WrenchStamped'],
        Float64MultiArray=t['std_msgs/msg/Float64MultiArray'],
        MultiArrayLayout=t['std_msgs/msg/MultiArrayLayout'],
        MultiArrayDimension=t['std_msgs/msg/MultiArrayDimension'],
        PointCloud2=t['sensor_msgs/msg/PointCloud2'],
        PointField=t['sensor_msgs/msg/PointField'],
        String=t['std_msgs/msg/String'],
        JointState=t['sensor_msgs/msg/JointState'],
        Odometry=t['nav_msgs/msg/Odometry'],
        Pose=t['geometry_msgs/msg/Pose'],
        Point=t['geometry_msgs/msg/Point'],
        Quaternion=t['geometry_msgs/msg/Quaternion'],
        PoseWithCovariance=t['geometry_msgs/msg/PoseWithCovariance'],
        Twist=t['geometry_msgs/msg/Twist'],
        TwistWithCovariance=t['geometry_msgs/msg/TwistWithCovariance'],
        PoseStamped=t['geometry_msgs/msg/PoseStamped'],
        Clock=t['rosgraph_msgs/msg/Clock'],
        uint8_sequence=np.asarray,
    )
