"""
Topic names, message types, QoS and frames of the package: ``msg_config/topics.yaml``.

Imports nothing of the model (nor numba), so that the loopback-environment helper and
the launch file can read the config cheaply.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import yaml

__all__ = ["load_topic_config", "msg_config_dir"]


def msg_config_dir() -> Path:
    """The ``msg_config`` folder: installed share (colcon/pip) or the source tree."""
    package_dir = Path(__file__).resolve().parents[1]
    candidates = [package_dir.parent / "msg_config"]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.insert(0, Path(get_package_share_directory("terrain_soil")) / "msg_config")
    except Exception:  # noqa: BLE001 - no ament index outside a ROS install
        pass
    candidates.append(Path(sys.prefix) / "share" / "terrain_soil" / "msg_config")
    for c in candidates:
        if (c / "topics.yaml").is_file():
            return c
    raise FileNotFoundError("msg_config/topics.yaml not found next to terrain_soil or in its share")


def load_topic_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read ``msg_config/topics.yaml`` (topic names, types, QoS, frames)."""
    path = Path(path) if path else msg_config_dir() / "topics.yaml"
    return yaml.safe_load(path.read_text())
