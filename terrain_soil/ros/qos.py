"""rclpy QoS profiles from the topic config: the one place turning a QosSpec into a QoSProfile."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from terrain_soil.bridge.topics import QosSpec

__all__ = ['qos_profile']


def qos_profile(spec: QosSpec) -> QoSProfile:
    """
    Build the rclpy QoS profile of one ``qos:`` entry of ``msg_config/topics.yaml``.

    Parameters
    ----------
    spec : QosSpec
        Policies by name (e.g. ``TopicConfig.odometry.qos``).

    Returns
    -------
    rclpy.qos.QoSProfile

    """
    return QoSProfile(
        reliability=ReliabilityPolicy[spec.reliability.upper()],
        history=HistoryPolicy[spec.history.upper()],
        depth=spec.depth,
        durability=DurabilityPolicy[spec.durability.upper()],
    )
