"""The ROS 2 adapters: node, diagnostics, replay and the loopback DDS environment (rclpy)."""
