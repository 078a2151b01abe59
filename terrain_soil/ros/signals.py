"""
Process handling of the node's ``main``: ``--help`` outside the ROS arguments, and signals.

Only the first SIGINT raises KeyboardInterrupt; after the first SIGINT or SIGTERM
further ones are ignored while the node shuts down (``ros2 launch`` forwards a second
SIGINT, which would otherwise interrupt ``destroy_node`` with a traceback).
"""

from __future__ import annotations

import signal
from typing import Any

from rclpy.utilities import remove_ros_args

__all__ = ['FirstInterrupt', 'ignore_signals', 'wants_help']


def wants_help(args: list[str]) -> bool:
    """Tell whether ``-h`` or ``--help`` is among the arguments that are not ROS arguments."""
    try:
        plain = remove_ros_args(args)
    except RuntimeError:
        # Invalid ROS arguments: rclpy.init reports them.
        return False
    return any(a in ('-h', '--help') for a in plain[1:])


def ignore_signals() -> None:
    """Ignore further SIGINT and SIGTERM: the node is shutting down already."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)


class FirstInterrupt:
    """A SIGINT handler that raises KeyboardInterrupt on the first signal only."""

    def __init__(self) -> None:
        self.seen = False

    def __call__(self, signum: int, frame: Any) -> None:
        """Raise KeyboardInterrupt the first time; later signals find the shutdown under way."""
        if not self.seen:
            self.seen = True
            raise KeyboardInterrupt
