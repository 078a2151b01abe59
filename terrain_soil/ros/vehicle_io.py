"""
One vehicle's topics on the node: its publishers, and what one tick sends on them.

The node makes one :class:`VehiclePublishers` per :class:`~terrain_soil.bridge.loop.Lane`
of its loop core: the one unnamed vehicle on the topics of ``msg_config/topics.yaml``,
or each vehicle of a fleet (``vehicles.names``) under ``/terrain_soil/<name>/``. The
layout of its snapshot goes out once, latched.
"""

from __future__ import annotations

from typing import Any

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String
from terrain_soil.bridge.loop import Lane, LaneTick
from terrain_soil.bridge.messages import layout_yaml
from terrain_soil.bridge.topics import TopicSpec
from terrain_soil.ros.message_types import MESSAGE_TYPES
from terrain_soil.ros.qos import qos_profile

__all__ = ['VehiclePublishers', 'publisher_of']


def publisher_of(node: Node, msg_type: Any, spec: TopicSpec, **names: str) -> Any:
    """Create a publisher of one output of the topic config ({wheel} filled in)."""
    return node.create_publisher(msg_type, spec.name(**names), qos_profile(spec.qos))


class VehiclePublishers:
    """
    The snapshot, totals, per-wheel wrench and layout publishers of one vehicle.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns them.
    lane : Lane
        The vehicle (its topics, wheels and frames).

    """

    def __init__(self, node: Node, lane: Lane) -> None:
        topics = lane.topics
        self.name = lane.name
        self._frames = lane.wheel_frames
        self._wrench = [
            publisher_of(node, WrenchStamped, topics.wheel_wrench, wheel=w)
            for w in lane.wheel_names
        ]
        self._snapshot = publisher_of(node, Float64MultiArray, topics.wheel_snapshot)
        self._totals = publisher_of(node, Float64MultiArray, topics.vehicle_totals)
        self._layout = publisher_of(node, String, topics.layout)
        # Latched (transient local): sent once, late subscribers still get it.
        self._layout.publish(String(data=layout_yaml(lane.wheel_names, topics)))

    def publish(self, lane_tick: LaneTick, time_s: float) -> None:
        """Send one tick's snapshot, totals and the wrenches due, stamped at ``time_s``."""
        self._snapshot.publish(lane_tick.snapshot_msg(MESSAGE_TYPES))
        self._totals.publish(lane_tick.totals_msg(MESSAGE_TYPES))
        for i, msg in lane_tick.wrench_msgs(MESSAGE_TYPES, self._frames, time_s):
            self._wrench[i].publish(msg)
