"""rclpy's message classes as the MessageTypes namespace of the bridge's builders."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import (
    Point,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    Quaternion,
    Twist,
    TwistWithCovariance,
    Vector3,
    Wrench,
    WrenchStamped,
)
from nav_msgs.msg import Odometry
import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2, PointField
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout, String
from terrain_soil.bridge.messages import MessageTypes

__all__ = ['MESSAGE_TYPES']

#: rclpy message classes for :mod:`terrain_soil.bridge.messages` and
#: :mod:`terrain_soil.bridge.input_messages`; rclpy copies bytes at once but a NumPy
#: array value by value, hence ``uint8_sequence``.
MESSAGE_TYPES = MessageTypes(
    Header=Header,
    Time=Time,
    Vector3=Vector3,
    Wrench=Wrench,
    WrenchStamped=WrenchStamped,
    Float64MultiArray=Float64MultiArray,
    MultiArrayLayout=MultiArrayLayout,
    MultiArrayDimension=MultiArrayDimension,
    PointCloud2=PointCloud2,
    PointField=PointField,
    String=String,
    JointState=JointState,
    Odometry=Odometry,
    Pose=Pose,
    Point=Point,
    Quaternion=Quaternion,
    PoseWithCovariance=PoseWithCovariance,
    Twist=Twist,
    TwistWithCovariance=TwistWithCovariance,
    PoseStamped=PoseStamped,
    Clock=Clock,
    uint8_sequence=np.ndarray.tobytes,
)
