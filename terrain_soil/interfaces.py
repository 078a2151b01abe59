"""
Messages <-> model: the one conversion layer shared by the node, the bag tool and the demo.

Inputs are read by attribute only, so the same code takes rclpy messages and
rosbags dataclasses. Outputs are built through a :class:`MessageTypes`
namespace of message classes with every field passed by keyword, which both
rclpy message classes and rosbags typestore dataclasses accept; the node
passes rclpy's classes, the bag tool the typestore's. The topic names, types,
QoS and the all-wheel layout live in ``msg_config/topics.yaml``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml

from terrain_soil.model import (
    VEHICLE_FIELDS, WHEEL_FIELDS, ModelError, StepResult, TerrainModel, WheelStates, wheel_states_from_vehicle,
)
from terrain_soil.params import TerrainParams

__all__ = [
    "InputTracker",
    "MessageTypes",
    "Rejection",
    "load_topic_config",
    "msg_config_dir",
    "snapshot_layout",
    "stamp_to_s",
    "s_to_stamp",
    "yaw_from_quaternion",
    "wheel_wrench_msg",
    "wheel_snapshot_msg",
    "vehicle_totals_msg",
    "soil_map_columns",
    "soil_map_msg",
    "SoilMapJob",
]

#: A message type namespace: attributes Header, Time, Vector3, Wrench, WrenchStamped,
#: Float64MultiArray, MultiArrayLayout, MultiArrayDimension, PointCloud2, PointField, and
#: uint8_sequence, which turns a uint8 NumPy array into what the message classes take for
#: a uint8[] field fastest (rclpy copies bytes at once but a NumPy array value by value).
MessageTypes = SimpleNamespace


def msg_config_dir() -> Path:
    """The ``msg_config`` folder: installed share (colcon/pip) or the source tree."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / "msg_config"]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.insert(0, Path(get_package_share_directory("terrain_soil")) / "msg_config")
    except Exception:  # noqa: BLE001 - no ament index outside a ROS install
        pass
    candidates.append(Path(__file__).resolve().parents[1] / "share" / "terrain_soil" / "msg_config")
    for c in candidates:
        if (c / "topics.yaml").is_file():
            return c
    raise FileNotFoundError("msg_config/topics.yaml not found next to terrain_soil or in its share")


def load_topic_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read ``msg_config/topics.yaml`` (topic names, types, QoS, frames)."""
    path = Path(path) if path else msg_config_dir() / "topics.yaml"
    return yaml.safe_load(path.read_text())


# --- small conversions ----------------------------------------------------------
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


# --- inputs -------------------------------------------------------------------------
@dataclass(frozen=True)
class Rejection:
    """Why an input message was not used: a counter key and one line for people."""

    kind: str
    detail: str


@dataclass
class _Pose:
    stamp_s: float
    x_m: float
    y_m: float
    yaw_rad: float


@dataclass
class _Twist:
    stamp_s: float
    vx_m_s: float
    vy_m_s: float
    yaw_rate_rad_s: float


@dataclass
class InputTracker:
    """
    Newest valid vehicle inputs, with every rejected message counted.

    Feed it JointState, Odometry and (optionally) PoseStamped messages in
    arrival order; ask it for the wheel states at a time. It checks for NaN and
    Inf, out-of-order and duplicate stamps, absurd speeds, and a clock that
    jumps back by more than ``reset_jump_s`` (a simulator reset: the tracker
    clears itself and reports it, and the caller resets the model). When the
    odometry pose is absent (all zero) or frozen while the twist says the
    vehicle moves, and no PoseStamped topic feeds it, the pose is integrated
    from the twist.

    Parameters
    ----------
    params : TerrainParams
        Wheel and joint names, wheel positions.
    max_speed_m_s : float
        Odometry speeds above this are rejected [m/s].
    reset_jump_s : float, default 1.0
        A stamp this far behind the previous one of its stream means the clock was reset [s].
    """

    params: TerrainParams
    max_speed_m_s: float = 40.0
    reset_jump_s: float = 1.0
    counts: dict[str, int] = field(default_factory=dict)
    last_rejection: Rejection | None = None
    ignored_joints: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        names = self.params.wheel_names
        self._spin_index = {j: i for i, j in enumerate(self.params["vehicle.spin_joint_names"])}
        self._steer_index = {j: i for i, j in enumerate(self.params["vehicle.steer_joint_names"]) if j}
        self._n = len(names)
        self.clear()

    def clear(self) -> None:
        """Forget every input (after a reset)."""
        self._spin = np.zeros(self._n)
        self._steer = np.zeros(self._n)
        self._seen_spin = np.zeros(self._n, dtype=bool)
        self._joint_stamp: float | None = None
        self._odom_stamp: float | None = None
        self._pose_stamp: float | None = None
        self._pose: _Pose | None = None
        self._twist: _Twist | None = None
        self._odom_pose_prev: tuple[float, float, float] | None = None
        self._integrate = False
        self._external_pose = False

    # --- bookkeeping ---------------------------------------------------------------
    def _reject(self, kind: str, detail: str) -> Rejection:
        self.counts[kind] = self.counts.get(kind, 0) + 1
        self.last_rejection = Rejection(kind, detail)
        return self.last_rejection

    def _check_stamp(self, topic: str, stamp_s: float, previous: float | None) -> str | Rejection:
        """'ok', 'reset', or a Rejection for a stamp on one stream."""
        if not math.isfinite(stamp_s):
            return self._reject("non_finite", f"{topic}: stamp is not finite")
        # Per stream: another stream may lag this one by more than reset_jump_s.
        if previous is not None and stamp_s < previous - self.reset_jump_s:
            self.counts["clock_reset"] = self.counts.get("clock_reset", 0) + 1
            self.clear()
            return "reset"
        if previous is not None:
            if stamp_s == previous:
                return self._reject("duplicate_stamp", f"{topic}: duplicate stamp {stamp_s:.6f} s")
            if stamp_s < previous:
                return self._reject(
                    "out_of_order", f"{topic}: stamp {stamp_s:.6f} s older than {previous:.6f} s"
                )
        return "ok"

    # --- messages ------------------------------------------------------------------
    def add_joint_state(self, msg: Any, stamp_s: float) -> str | Rejection:
        """
        Take a ``sensor_msgs/JointState``: spin rates of the wheel joints, steer angles.

        Joints that are neither wheel spin nor steering joints are ignored (and
        listed in :attr:`ignored_joints`). Returns 'ok', 'reset' or a Rejection.
        """
        names = list(msg.name)
        velocity = np.asarray(msg.velocity, dtype=float)
        position = np.asarray(msg.position, dtype=float)
        spin_updates: list[tuple[int, float]] = []
        steer_updates: list[tuple[int, float]] = []
        for k, name in enumerate(names):
            if name in self._spin_index:
                if k >= len(velocity):
                    return self._reject("missing_velocity", f"joint_states: {name} has no velocity")
                if not math.isfinite(velocity[k]):
                    return self._reject("non_finite", f"joint_states: {name} velocity is {velocity[k]}")
                spin_updates.append((self._spin_index[name], float(velocity[k])))
            elif name in self._steer_index:
                if k >= len(position) or not math.isfinite(position[k]):
                    return self._reject("non_finite", f"joint_states: {name} position is not finite")
                steer_updates.append((self._steer_index[name], float(position[k])))
            else:
                self.ignored_joints.add(name)
        if not spin_updates and not steer_updates:
            return self._reject(
                "no_wheel_joints",
                f"joint_states: none of the configured wheel joints in {names[:6]}",
            )
        status = self._check_stamp("joint_states", stamp_s, self._joint_stamp)
        if isinstance(status, Rejection):
            return status
        for i, v in spin_updates:
            self._spin[i] = v
            self._seen_spin[i] = True
        for i, v in steer_updates:
            self._steer[i] = v
        self._joint_stamp = stamp_s
        return status

    def add_odometry(self, msg: Any, stamp_s: float) -> str | Rejection:
        """Take a ``nav_msgs/Odometry``: twist always, pose unless absent or frozen."""
        p = msg.pose.pose.position
        q = msg.pose.pose.orientation
        t = msg.twist.twist
        values = (p.x, p.y, q.x, q.y, q.z, q.w, t.linear.x, t.linear.y, t.angular.z)
        if not all(math.isfinite(v) for v in values):
            return self._reject("non_finite", "odom: pose or twist has NaN or Inf")
        speed = math.hypot(t.linear.x, t.linear.y)
        if speed > self.max_speed_m_s:
            return self._reject(
                "absurd_speed", f"odom: speed {speed:.1f} m/s above {self.max_speed_m_s:.1f} m/s"
            )
        status = self._check_stamp("odom", stamp_s, self._odom_stamp)
        if isinstance(status, Rejection):
            return status
        twist = _Twist(stamp_s, float(t.linear.x), float(t.linear.y), float(t.angular.z))
        quat_norm = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w
        pose_now = (float(p.x), float(p.y), yaw_from_quaternion(q) if quat_norm > 0.5 else 0.0)
        # A pose that does not move while the twist does is not a pose (all zero: absent).
        # Once found so, it stays replaced while it stays put, even at standstill; a
        # vehicle standing at the origin with a real pose is left alone.
        moving = speed > 0.05 or self._integrate
        pose_absent = quat_norm < 0.5 or (pose_now == (0.0, 0.0, 0.0) and moving)
        frozen = self._odom_pose_prev == pose_now and moving
        if not self._external_pose:
            # Re-decided on every message: a pose that starts moving is used again.
            self._integrate = pose_absent or frozen
            if self._integrate:
                self._advance_integrated(twist)
            else:
                self._pose = _Pose(stamp_s, *pose_now)
        self._odom_pose_prev = pose_now
        self._twist = twist
        self._odom_stamp = stamp_s
        return status

    def add_pose(self, msg: Any, stamp_s: float) -> str | Rejection:
        """Take a ``geometry_msgs/PoseStamped`` pose (e.g. UTM); it overrides the odometry pose."""
        p = msg.pose.position
        q = msg.pose.orientation
        if not all(math.isfinite(v) for v in (p.x, p.y, q.x, q.y, q.z, q.w)):
            return self._reject("non_finite", "pose: NaN or Inf")
        status = self._check_stamp("pose", stamp_s, self._pose_stamp)
        if isinstance(status, Rejection):
            return status
        self._external_pose = True
        self._integrate = False
        self._pose = _Pose(stamp_s, float(p.x), float(p.y), yaw_from_quaternion(q))
        self._pose_stamp = stamp_s
        return status

    def _advance_integrated(self, twist: _Twist) -> None:
        prev = self._pose
        if prev is None:
            self._pose = _Pose(twist.stamp_s, 0.0, 0.0, 0.0)
            return
        last = self._twist or twist
        dt = max(0.0, twist.stamp_s - prev.stamp_s)
        yaw_mid = prev.yaw_rad + 0.5 * last.yaw_rate_rad_s * dt
        c, s = math.cos(yaw_mid), math.sin(yaw_mid)
        self._pose = _Pose(
            twist.stamp_s,
            prev.x_m + (c * last.vx_m_s - s * last.vy_m_s) * dt,
            prev.y_m + (s * last.vx_m_s + c * last.vy_m_s) * dt,
            prev.yaw_rad + last.yaw_rate_rad_s * dt,
        )

    # --- queries ---------------------------------------------------------------------
    @property
    def integrating_twist(self) -> bool:
        """True when the pose comes from integrating the odometry twist."""
        return self._integrate

    def input_age_s(self, now_s: float) -> float:
        """Age of the oldest of the needed inputs (joints, twist, pose) at ``now_s`` [s]."""
        stamps = [self._joint_stamp, self._odom_stamp, self._pose.stamp_s if self._pose else None]
        if any(s is None for s in stamps):
            return math.inf
        return now_s - min(stamps)  # type: ignore[type-var]

    def missing_wheels(self) -> list[str]:
        """Configured wheels whose spin joint has not been seen."""
        return [w for w, seen in zip(self.params.wheel_names, self._seen_spin) if not seen]

    def wheel_states(self, now_s: float) -> WheelStates | None:
        """
        Wheel states at ``now_s``: the newest pose advanced by the newest twist.

        Returns None until joints, twist and pose have all arrived.
        """
        if self._pose is None or self._twist is None or self._joint_stamp is None:
            return None
        tw = self._twist
        dt = max(0.0, now_s - self._pose.stamp_s)
        yaw = self._pose.yaw_rad + tw.yaw_rate_rad_s * dt
        yaw_mid = self._pose.yaw_rad + 0.5 * tw.yaw_rate_rad_s * dt
        c, s = math.cos(yaw_mid), math.sin(yaw_mid)
        return wheel_states_from_vehicle(
            self.params,
            x_m=self._pose.x_m + (c * tw.vx_m_s - s * tw.vy_m_s) * dt,
            y_m=self._pose.y_m + (s * tw.vx_m_s + c * tw.vy_m_s) * dt,
            yaw_rad=yaw,
            vx_m_s=tw.vx_m_s,
            vy_m_s=tw.vy_m_s,
            yaw_rate_rad_s=tw.yaw_rate_rad_s,
            spin_rad_s=self._spin.copy(),
            steer_rad=self._steer.copy(),
        )

    def vehicle_pose(self) -> tuple[float, float, float] | None:
        """Newest (x, y, yaw) of the vehicle base, or None."""
        return None if self._pose is None else (self._pose.x_m, self._pose.y_m, self._pose.yaw_rad)


# --- outputs -------------------------------------------------------------------------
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


def soil_map_columns(columns: dict[str, np.ndarray], centre_xy: tuple[float, float],
                     radius_m: float) -> dict[str, np.ndarray]:
    """
    The columns a soil map shows: within ``radius_m`` of ``centre_xy`` with a rut of at
    least 0.1 mm; ``x_m``, ``y_m``, ``rut_depth_m`` and ``top_density_kg_m3``.

    Takes the columns of :meth:`SoilGrid.columns`, or its own output (it is idempotent).
    """
    dx = columns["x_m"] - centre_xy[0]
    dy = columns["y_m"] - centre_xy[1]
    keep = (dx * dx + dy * dy <= radius_m * radius_m) & (columns["rut_depth_m"] >= 1e-4)
    top = (columns["top_density_kg_m3"] if "top_density_kg_m3" in columns
           else columns["density_kg_m3"][:, 0])
    return {"x_m": columns["x_m"][keep], "y_m": columns["y_m"][keep],
            "rut_depth_m": columns["rut_depth_m"][keep], "top_density_kg_m3": top[keep]}


def soil_map_msg(types: MessageTypes, columns: dict[str, np.ndarray], stamp_s: float,
                 frame_id: str, centre_xy: tuple[float, float], radius_m: float,
                 origin_xy: tuple[float, float] = (0.0, 0.0)) -> Any:
    """
    ``sensor_msgs/PointCloud2`` of disturbed soil columns near ``centre_xy``.

    Fields x, y, z (float32, relative to ``origin_xy`` so that float32 keeps
    centimetres far from the world origin; z = minus rut depth), rut_depth and
    density (g/cm^3 of the top layer). Only columns with a rut of at least
    0.1 mm are sent.
    """
    shown = soil_map_columns(columns, centre_xy, radius_m)
    rut = shown["rut_depth_m"]
    points = np.zeros(len(rut), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                                       ("rut_depth", "<f4"), ("density", "<f4")])
    points["x"] = shown["x_m"] - origin_xy[0]
    points["y"] = shown["y_m"] - origin_xy[1]
    points["z"] = -rut
    points["rut_depth"] = rut
    points["density"] = shown["top_density_kg_m3"] / 1000.0
    float32 = 7
    fields = [types.PointField(name=name, offset=4 * i, datatype=float32, count=1)
              for i, name in enumerate(points.dtype.names)]
    return types.PointCloud2(
        header=_header(types, stamp_s, frame_id), height=1, width=len(points), fields=fields,
        is_bigendian=False, point_step=20, row_step=20 * len(points),
        data=types.uint8_sequence(np.frombuffer(points.tobytes(), dtype=np.uint8)), is_dense=True,
    )


class SoilMapJob:
    """
    A soil map (:func:`soil_map_msg`) read from the model's soil a few tiles at a time.

    Reading the columns near the vehicle takes milliseconds, longer than a tick
    of a fast loop; the node spreads it over several ticks with
    :meth:`advance`, the bag tool reads everything at once. Densities are read
    relaxed to the model time (the rebound of soil the wheels have left). A soil
    reset or load while the job runs abandons it.

    Parameters
    ----------
    model : TerrainModel
        The model whose soil to map.
    centre_xy : tuple of float
        Centre of the map, world frame [m].
    radius_m : float
        Radius of the map [m].
    stamp_s : float
        Stamp of the message [s].
    frame_id : str
        Frame of the points (the world frame).
    """

    def __init__(self, model: TerrainModel, centre_xy: tuple[float, float], radius_m: float,
                 stamp_s: float, frame_id: str) -> None:
        self._model = model
        self._generation = model.grid.generation
        self._tiles = model.grid.tiles_near(centre_xy, radius_m)
        self._next = 0
        self._parts: list[dict[str, np.ndarray]] = []
        self._args = (stamp_s, frame_id, centre_xy, radius_m)
        self.done = False

    def advance(self, types: MessageTypes, max_tiles: int | None = None) -> Any:
        """Read up to ``max_tiles`` more tiles (all when None); the message once all are read."""
        if self.done:
            return None
        model = self._model
        if model.grid.generation != self._generation:
            self.done = True
            return None
        stop = len(self._tiles) if max_tiles is None else min(len(self._tiles), self._next + max_tiles)
        stamp_s, frame_id, centre_xy, radius_m = self._args
        columns = model.grid.columns(tiles=self._tiles[self._next:stop], now_s=model.time_s,
                                     time_constant_s=model.params["soil.time_constant_s"])
        self._parts.append(soil_map_columns(columns, centre_xy, radius_m))
        self._next = stop
        if stop < len(self._tiles):
            return None
        self.done = True
        columns = {key: np.concatenate([part[key] for part in self._parts]) for key in self._parts[0]}
        return soil_map_msg(types, columns, stamp_s, frame_id, centre_xy, radius_m)


# --- the update decision and the layout text, shared by the node and the bag tool -----------
__all__ += ["layout_yaml", "output_divider", "step_or_zero", "wrench_wheels"]


def output_divider(update_rate_hz: float, rate_hz: float) -> int:
    """Publish an output every n-th update so that its rate is close to ``rate_hz`` [-]."""
    return max(1, int(round(update_rate_hz / rate_hz)))


def wrench_wheels(tick: int, n_wheels: int, every: int) -> range:
    """
    The wheels whose wrench goes out on update ``tick`` (0 for the first).

    Each wheel's wrench goes out every ``every``-th update, wheel i on the updates
    with ``(tick - i) % every == 0``: staggered, so that a fast loop publishes a
    few wrenches per update instead of all of them on one update in ``every``.
    """
    return range(tick % every, n_wheels, every)


def step_or_zero(model: TerrainModel, tracker: InputTracker, now_s: float, dt_s: float,
                 stale_timeout_s: float) -> tuple[StepResult, bool, str | None]:
    """
    One update at ``now_s``: a model step with the tracker's inputs, or zero forces.

    The inputs are stale when the oldest of them is more than ``stale_timeout_s``
    away from ``now_s`` (either way) or one has not arrived; the step is at most
    ``stale_timeout_s`` long, so that a stalled caller does not make one huge step.

    Parameters
    ----------
    model : TerrainModel
        The model to step.
    tracker : InputTracker
        Newest inputs.
    now_s : float
        Clock time of the update [s].
    dt_s : float
        Time since the previous update [s].
    stale_timeout_s : float
        ``stale_input_timeout_s`` [s].

    Returns
    -------
    tuple
        (result, stale, error): ``stale`` is True when the inputs were stale or
        missing; ``error`` is the ModelError text when the step failed (zero forces
        are returned then), else None.
    """
    states = None
    if abs(tracker.input_age_s(now_s)) <= stale_timeout_s:
        states = tracker.wheel_states(now_s)
    if states is None:
        return model.zero_result(), True, None
    try:
        result = model.step(min(dt_s, stale_timeout_s), states)
        if not (np.all(np.isfinite(result.wheel_table())) and np.all(np.isfinite(result.vehicle_row()))):
            raise ModelError("the step gave a non-finite output")
    except ModelError as err:
        return model.zero_result(), False, str(err)
    return result, False, None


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
