"""
Loopback DDS environment of the benchmarks, set when this module is imported.

The RMW reads these variables when the first rclpy context starts, so a
benchmark imports this module before ``rclpy`` and the message packages: its
name sorts ahead of them in the google import order that ament_flake8 checks
(and that ruff's isort writes). It imports nothing that loads ``rclpy``. The
node processes a benchmark starts inherit the environment, so all DDS traffic
stays on loopback, in a domain of this process (terrain_soil.ros.env).
"""

from __future__ import annotations

from terrain_soil.ros.env import reserve_domain_id, set_loopback_env

__all__ = ['ROS_DOMAIN_ID']

#: ROS domain of this benchmark process, held until it exits [-].
ROS_DOMAIN_ID = reserve_domain_id()
set_loopback_env(ROS_DOMAIN_ID)
