"""
Message builders of the outputs and small conversions, shared by the node, the bag tool and
the demo.

Outputs are built through a :class:`MessageTypes` namespace of message classes with every
field passed by keyword, which both rclpy message classes and rosbags typestore dataclasses
accept; the node passes rclpy's classes, the bag tool the typestore's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml

from terrain_soil.core.model import VEHICLE_FIELDS, WHEEL_FIELDS

__all__ = [
    "MessageTypes",
    "layout_yaml",
    "s_to_stamp",
    "snapshot_layout",
    "stamp_to_s",
    "vehicle_totals_msg",
    "wheel_snapshot_msg",
    "wheel_wrench_msg",
    "yaw_from_quaternion",
]

#: A message type namespace: attributes Header, Time, Vector3, Wrench, WrenchStamped,
#: Float64MultiArray, MultiArrayLayout, MultiArrayDimension, PointCloud2, PointField, and
#: uint8_sequence, which turns a uint8 NumPy array into what the message classes take for
#: a uint8[] field fastest (rclpy copies bytes at once but a NumPy array value by value).
MessageTypes = SimpleNamespace


def stamp_to_s(stamp: Any) -> float:
    """``builtin_interfaces/Time`` (sec, nanosec) to seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def s_to_stamp(time_s: float) -> tuple[int, int]:
    """Seconds to (sec, nanosec), nanosec in [0, 1e9)."""
    total_ns = int(round(time_s * 1e9))
    return total_ns // 1_000_000_000, total_ns % 1_000_000_000


def yaw_from_quaternion(q: Any) -> float:
    """Yaw (rotation about z) of a ``geometry_msgs/Quaternion`` [rad]."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def snapshot_layout(wheel_names: Sequence[str]) -> dict[str, Any]:
    """
    Layout of the all-wheel snapshot (``std_msgs/Float64MultiArray``).

    ``data[0]`` is the model time [s] (``layout.data_offset`` = 1), then a row per
    wheel with one column per field. The dimension labels carry the names:
    ``wheel=<name>,<name>,...`` and ``field=<name>,<name>,...``.
    """
    return {
        "data_offset": 1,
        "time_index": 0,
        "dims": [
            {"label": "wheel=" + ",".join(wheel_names), "size": len(wheel_names)},
            {"label": "field=" + ",".join(WHEEL_FIELDS), "size": len(WHEEL_FIELDS)},
        ],
        "fields": list(WHEEL_FIELDS),
        "wheels": list(wheel_names),
    }


def _header(types: MessageTypes, stamp_s: float, frame_id: str) -> Any:
    sec, nsec = s_to_stamp(stamp_s)
    return types.Header(stamp=types.Time(sec=sec, nanosec=nsec), frame_id=frame_id)


# Layouts are the same for every message of a topic: built once per message class.
_LAYOUTS: dict[tuple[Any, ...], Any] = {}


def _multiarray(types: MessageTypes, dims: tuple[tuple[str, int], ...], data: np.ndarray,
                offset: int) -> Any:
    key = (types.MultiArrayLayout, dims, offset)
    layout = _LAYOUTS.get(key)
    if layout is None:
        stride = []
        acc = 1
        for _, size in reversed(dims):
            acc *= size
            stride.append(acc)
        stride.reverse()
        layout = types.MultiArrayLayout(
            dim=[types.MultiArrayDimension(label=label, size=size, stride=st)
                 for (label, size), st in zip(dims, stride)],
            data_offset=offset,
        )
        _LAYOUTS[key] = layout
    return types.Float64MultiArray(layout=layout, data=np.ascontiguousarray(data, dtype=np.float64))


_FORCE_X, _FORCE_Y, _FORCE_Z, _TORQUE = (WHEEL_FIELDS.index(f) for f in (
    "force_x_n", "force_y_n", "force_z_n", "torque_n_m"))


def wheel_wrench_msg(types: MessageTypes, table: np.ndarray, index: int, stamp_s: float,
                     frame_id: str) -> Any:
    """
    ``geometry_msgs/WrenchStamped`` of one wheel in its own frame (x forward, y left, z up).

    ``table`` is a step's wheel table (:meth:`StepResult.wheel_table`). Force: the
    soil's force on the tire (net longitudinal, lateral, normal) [N]; torque about
    the spin axis y: the soil's reaction to the thrust [N m].
    """
    row = table[index].tolist()
    wrench = types.Wrench(
        force=types.Vector3(x=row[_FORCE_X], y=row[_FORCE_Y], z=row[_FORCE_Z]),
        torque=types.Vector3(x=0.0, y=-row[_TORQUE], z=0.0),
    )
    return types.WrenchStamped(header=_header(types, stamp_s, frame_id), wrench=wrench)


def wheel_snapshot_msg(types: MessageTypes, time_s: float, wheel_names: Sequence[str],
                       table: np.ndarray) -> Any:
    """The all-wheel snapshot of one step (model time, wheel table), laid out by
    :func:`snapshot_layout`."""
    data = np.concatenate(([time_s], np.asarray(table, dtype=np.float64).ravel()))
    dims = (("wheel=" + ",".join(wheel_names), len(wheel_names)),
            ("field=" + ",".join(WHEEL_FIELDS), len(WHEEL_FIELDS)))
    return _multiarray(types, dims, data, 1)


def vehicle_totals_msg(types: MessageTypes, time_s: float, vehicle_row: np.ndarray) -> Any:
    """Vehicle totals (``data[0]`` model time, then :data:`VEHICLE_FIELDS`)."""
    data = np.concatenate(([time_s], vehicle_row))
    return _multiarray(types, (("field=" + ",".join(VEHICLE_FIELDS), len(VEHICLE_FIELDS)),), data, 1)



def layout_yaml(wheel_names: Sequence[str], topics: dict[str, Any]) -> str:
    """
    The text of the latched layout topic: the snapshot and totals layouts as YAML.

    Parameters
    ----------
    wheel_names : sequence of str
        Wheel order of the snapshot rows.
    topics : dict
        ``outputs`` section of ``msg_config/topics.yaml``.

    Returns
    -------
    str
        YAML with ``wheel_snapshot`` (see :func:`snapshot_layout`) and
        ``vehicle_totals`` (``data[0]`` time, then :data:`model.VEHICLE_FIELDS`).
    """
    snapshot = {"topic": topics["wheel_snapshot"]["topic"], **snapshot_layout(wheel_names)}
    totals = {
        "topic": topics["vehicle_totals"]["topic"],
        "data_offset": 1,
        "time_index": 0,
        "dims": [{"label": "field=" + ",".join(VEHICLE_FIELDS), "size": len(VEHICLE_FIELDS)}],
        "fields": list(VEHICLE_FIELDS),
    }
    return yaml.safe_dump({"wheel_snapshot": snapshot, "vehicle_totals": totals}, sort_keys=False)
