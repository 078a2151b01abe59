"""
Offline evaluation of a recorded drive: ``terrain-soil-eval BAG --params YAML --out DIR``.

The bag tool reads a rosbag2 recording (MCAP or sqlite3) with rosbags, feeds
its JointState, Odometry and optional PoseStamped messages through the same
:class:`~terrain_soil.bridge.InputTracker` the node uses, and steps the
:class:`~terrain_soil.core.model.TerrainModel` at a fixed rate in bag time (the
bag's receive timestamps, the clock ``ros2 bag play --clock`` would publish).
Stale inputs give :meth:`~terrain_soil.core.model.TerrainModel.zero_result`, as in
the node. Into DIR it writes:

- ``outputs/``: a rosbag2 (MCAP) with the node's output topics, built with the
  :mod:`terrain_soil.bridge` builders from the rosbags typestore classes;
- ``wheels.csv``: one row per wheel per step;
- ``summary.json``: distance, duration, energy per wheel and mechanism, power,
  sinkage, slide-out margin and the input rejections;
- ``sinkage.png``, ``power.png``, ``energy.png``, ``rut_map.png``.

Every output is a function of the bag and the parameters only (no wall-clock
values, fixed PNG metadata), so two runs give identical bytes. A bag that
cannot be evaluated is refused with one line on stderr that says what the bag
does contain, and exit code 2.

This is the only module of terrain_soil (besides the :mod:`terrain_soil.ros.replay`
adapter) that imports rosbags; :mod:`terrain_soil.demo.run` and
:mod:`terrain_soil.demo.vehicle` reuse its writers and summaries.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import shutil
import signal
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any, TextIO

import numpy as np
import yaml
from numpy.typing import NDArray
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from terrain_soil.bridge.loop import output_divider, step_or_zero, wrench_wheels
from terrain_soil.bridge.messages import layout_yaml, s_to_stamp, stamp_to_s, vehicle_totals_msg, wheel_snapshot_msg, wheel_wrench_msg
from terrain_soil.bridge.soil_map import SoilMapJob
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.bridge.inputs import InputTracker, Rejection
from terrain_soil.bridge.messages import MessageTypes
from terrain_soil.core.model import MECHANISMS, VEHICLE_FIELDS, WHEEL_FIELDS, StepResult, TerrainModel
from terrain_soil.core.params import ParamError, TerrainParams

__all__ = [
    "BagEvalError",
    "CSV_COLUMNS",
    "EvalResult",
    "BackgroundBagWriter",
    "OutputBagWriter",
    "ResultLog",
    "TopicSelection",
    "bag_topics",
    "evaluate_bag",
    "format_wheel_table",
    "iter_messages",
    "jazzy_typestore",
    "log_from_output_messages",
    "main",
    "message_types",
    "read_inputs",
    "read_output_bag",
    "select_topics",
    "summarize",
    "write_input_bag",
    "write_outputs",
    "write_plots",
    "write_wheels_csv",
]

EXIT_REFUSED = 2
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
OUTPUT_BAG_NAME = "outputs"

_FIRST_COLUMNS = ("sinkage_m", "force_x_n", "force_y_n", "force_z_n", "power_w",
                  "power_compaction_w", "power_longitudinal_bulldozing_w",
                  "power_lateral_bulldozing_w", "power_shear_w", "energy_j")
#: wheels.csv columns after ``time_s`` and ``wheel``.
CSV_COLUMNS = _FIRST_COLUMNS + tuple(f for f in WHEEL_FIELDS if f not in _FIRST_COLUMNS)
_POWER_FIELDS = tuple(f"power_{m}_w" for m in MECHANISMS)
# Header stamps this far from the receive times are in another time base (sim vs wall).
_STAMP_OFFSET_LIMIT_S = 1.0
# A pose step longer than this is a jump (another pose source), not travelled distance.
_PATH_JUMP_M = 50.0


class BagEvalError(RuntimeError):
    """A bag or option the evaluator cannot use; the one-line message says what the bag holds."""


# --- typestore ------------------------------------------------------------------------
def jazzy_typestore() -> Typestore:
    """The rosbags typestore of ROS 2 Jazzy's standard messages."""
    return get_typestore(Stores.ROS2_JAZZY)


def message_types(typestore: Typestore) -> MessageTypes:
    """The :data:`~terrain_soil.bridge.MessageTypes` namespace of a rosbags typestore."""
    t = typestore.types
    return SimpleNamespace(
        Header=t["std_msgs/msg/Header"],
        Time=t["builtin_interfaces/msg/Time"],
        Vector3=t["geometry_msgs/msg/Vector3"],
        Wrench=t["geometry_msgs/msg/Wrench"],
        WrenchStamped=t["geometry_msgs/msg/WrenchStamped"],
        Float64MultiArray=t["std_msgs/msg/Float64MultiArray"],
        MultiArrayLayout=t["std_msgs/msg/MultiArrayLayout"],
        MultiArrayDimension=t["std_msgs/msg/MultiArrayDimension"],
        PointCloud2=t["sensor_msgs/msg/PointCloud2"],
        PointField=t["sensor_msgs/msg/PointField"],
        String=t["std_msgs/msg/String"],
        uint8_sequence=np.asarray,
    )


# --- reading ----------------------------------------------------------------------------
@dataclass(frozen=True)
class TopicSelection:
    """
    The input topics chosen in a bag.

    Attributes
    ----------
    joint_topic, odom_topic : str
        JointState and Odometry topics.
    pose_topic : str
        PoseStamped topic, '' for none.
    notes : tuple of str
        One line per choice that was not the configured one.
    """

    joint_topic: str
    odom_topic: str
    pose_topic: str = ""
    notes: tuple[str, ...] = ()


def _describe_topics(topics: dict[str, tuple[str, int]]) -> str:
    if not topics:
        return "no topics"
    return ", ".join(f"{name} ({msgtype}, {count} msgs)" for name, (msgtype, count) in sorted(topics.items()))


def select_topics(topics: dict[str, tuple[str, int]], *, joint_topic: str | None = None,
                  odom_topic: str | None = None, pose_topic: str | None = None,
                  topic_config: dict[str, Any] | None = None) -> TopicSelection:
    """
    Choose the input topics of a bag from flags, ``msg_config/topics.yaml`` and the types present.

    A topic given by flag must exist with the right type. A configured topic that
    is absent is replaced by the only topic of its type, if there is exactly one.

    Parameters
    ----------
    topics : dict
        ``topic -> (message type, message count)`` of the bag.
    joint_topic, odom_topic, pose_topic : str, optional
        Topics named on the command line.
    topic_config : dict, optional
        The parsed topics.yaml; read from msg_config when omitted.

    Returns
    -------
    TopicSelection

    Raises
    ------
    BagEvalError
        When a needed topic is missing or ambiguous; the message lists the bag's topics
        and the flag to use.
    """
    cfg = topic_config or load_topic_config()
    inputs = cfg["inputs"]
    notes: list[str] = []

    def pick(kind: str, flag: str, requested: str | None, configured: str, msgtype: str) -> str:
        if requested:
            if requested not in topics:
                raise BagEvalError(f"{flag} {requested} is not in the bag; it holds "
                                   f"{_describe_topics(topics)}")
            if topics[requested][0] != msgtype:
                raise BagEvalError(f"{requested} is {topics[requested][0]}, not {msgtype}; "
                                   f"pass {flag} with a {msgtype} topic")
            return requested
        if configured in topics and topics[configured][0] == msgtype:
            return configured
        candidates = sorted(name for name, (t, _) in topics.items() if t == msgtype)
        if len(candidates) == 1:
            notes.append(f"{kind}: using {candidates[0]} ({msgtype}); {configured} is not in the bag")
            return candidates[0]
        if not candidates:
            raise BagEvalError(f"no {msgtype} topic ({kind}) in the bag; it holds "
                               f"{_describe_topics(topics)}; pass {flag} TOPIC to name one")
        raise BagEvalError(f"several {msgtype} topics in the bag ({', '.join(candidates)}); "
                           f"pass {flag} to choose one")

    joint = pick("joint states", "--joint-topic", joint_topic,
                 inputs["joint_states"]["topic"], JOINT_STATE_TYPE)
    odom = pick("odometry", "--odom-topic", odom_topic, inputs["odometry"]["topic"], ODOMETRY_TYPE)
    pose = ""
    configured_pose = inputs.get("pose", {}).get("topic", "") or ""
    if pose_topic or configured_pose:
        pose = pick("pose", "--pose-topic", pose_topic, configured_pose, POSE_TYPE)
    else:
        spare = sorted(name for name, (t, _) in topics.items() if t == POSE_TYPE)
        if spare:
            notes.append(f"pose: {', '.join(spare)} ({POSE_TYPE}) not used; pass --pose-topic to use it")
    return TopicSelection(joint, odom, pose, tuple(notes))


@dataclass(frozen=True)
class InputMessage:
    """One input message: receive time, kind ('joint', 'odom', 'pose'), header stamp and message."""

    log_time_ns: int
    kind: str
    stamp_s: float
    msg: Any


@dataclass
class BagInputs:
    """The input messages of a bag, in receive order, with what is known about the bag."""

    messages: list[InputMessage]
    selection: TopicSelection
    topics: dict[str, tuple[str, int]]
    storage: str
    start_ns: int
    end_ns: int
    notes: list[str] = field(default_factory=list)
    stamps_from_receive_time: bool = False


def _metadata_topics(path: Path) -> str:
    """The topics a metadata.yaml names, for a refusal line (best effort)."""
    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        entries = [t.get("topic_metadata", {}) for t in meta.get("topics_with_message_count", [])]
        listed = [f"{e.get('name', '?')} ({e.get('type', 'type missing')})" for e in entries]
        return ", ".join(listed) or "no topics"
    except Exception:  # noqa: BLE001 - only decorates an error message
        return "an unreadable metadata.yaml"


def _check_bag_path(path: Path) -> None:
    if not path.exists():
        raise BagEvalError(f"{path} does not exist")
    if path.is_file():
        if path.suffix in (".mcap", ".db3") and (path.parent / "metadata.yaml").is_file():
            raise BagEvalError(f"{path} is a file of a rosbag2; pass its folder {path.parent}")
        raise BagEvalError(f"{path} is a file, not a rosbag2 folder (a folder with metadata.yaml "
                           "and .mcap or .db3 files)")
    if not (path / "metadata.yaml").is_file():
        storage = sorted(p.name for p in path.iterdir() if p.suffix in (".mcap", ".db3"))
        if storage:
            raise BagEvalError(f"{path} has {', '.join(storage)} but no metadata.yaml; "
                               f"recreate it with `ros2 bag reindex {path}`")
        raise BagEvalError(f"{path} is not a rosbag2 folder: no metadata.yaml and no .mcap or .db3 "
                           "files")


def _check_metadata_types(path: Path) -> None:
    """Refuse a metadata.yaml that names topics without their message types."""
    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        entries = [t["topic_metadata"] for t in meta["topics_with_message_count"]]
    except Exception:  # noqa: BLE001 - other metadata problems are reported by the reader
        return
    untyped = [str(e.get("name", "?")) for e in entries if not e.get("type")]
    if untyped:
        raise BagEvalError(f"{path}/metadata.yaml gives no message type for {', '.join(untyped)}; "
                           f"it names {_metadata_topics(path)}; `ros2 bag reindex {path}` rebuilds "
                           "it from the storage file")


def _deserializer(reader: AnyReader, fallback: Typestore) -> Callable[[bytes, str, str], Any]:
    """Decode with the bag's own definitions, else with the standard Jazzy ones."""

    def decode(raw: bytes, msgtype: str, topic: str) -> Any:
        if msgtype in reader.typestore.types:
            return reader.typestore.deserialize_cdr(raw, msgtype)
        if msgtype in fallback.types:
            return fallback.deserialize_cdr(raw, msgtype)
        raise BagEvalError(f"cannot decode {topic}: the bag has no definition of {msgtype} and it "
                           "is not a standard ROS 2 Jazzy message")

    return decode


def read_inputs(path: str | Path, *, joint_topic: str | None = None, odom_topic: str | None = None,
                pose_topic: str | None = None) -> BagInputs:
    """
    Read the input messages of a rosbag2 bag (MCAP or sqlite3).

    Parameters
    ----------
    path : str or Path
        The bag folder.
    joint_topic, odom_topic, pose_topic : str, optional
        Topics named on the command line (see :func:`select_topics`).

    Returns
    -------
    BagInputs

    Raises
    ------
    BagEvalError
        For a path that is not a bag, an empty, truncated or undecodable bag, or one
        without the needed topics; one line that says what the bag contains.
    """
    path = Path(path)
    _check_bag_path(path)
    _check_metadata_types(path)
    fallback = jazzy_typestore()
    try:
        reader = AnyReader([path], default_typestore=fallback)
        reader.open()
    except Exception as err:  # noqa: BLE001 - any failure of a foreign file becomes one line
        detail = " ".join(str(err).split()) or type(err).__name__
        raise BagEvalError(f"{path} cannot be opened as a rosbag2, it is truncated or corrupt "
                           f"({detail}); its metadata names {_metadata_topics(path)}") from err
    try:
        return _read_open(reader, path, fallback, joint_topic, odom_topic, pose_topic)
    finally:
        reader.close()


def _read_open(reader: AnyReader, path: Path, fallback: Typestore, joint_topic: str | None,
               odom_topic: str | None, pose_topic: str | None) -> BagInputs:
    topics: dict[str, tuple[str, int]] = {}
    for conn in reader.connections:
        old = topics.get(conn.topic, (conn.msgtype, 0))
        topics[conn.topic] = (conn.msgtype, old[1] + conn.msgcount)
    storage = _storage_of(path)
    if not topics:
        raise BagEvalError(f"{path} is an empty bag ({storage}): it has no topics")
    if sum(count for _, count in topics.values()) == 0:
        raise BagEvalError(f"{path} is an empty bag ({storage}): {_describe_topics(topics)}")
    selection = select_topics(topics, joint_topic=joint_topic, odom_topic=odom_topic,
                              pose_topic=pose_topic)
    kinds = {selection.joint_topic: "joint", selection.odom_topic: "odom"}
    if selection.pose_topic:
        kinds[selection.pose_topic] = "pose"
    for topic in kinds:
        if topics[topic][1] == 0:
            raise BagEvalError(f"{topic} has no messages; the bag holds {_describe_topics(topics)}")
    decode = _deserializer(reader, fallback)
    connections = [c for c in reader.connections if c.topic in kinds]
    messages: list[InputMessage] = []
    try:
        for conn, log_ns, raw in reader.messages(connections=connections):
            msg = decode(raw, conn.msgtype, conn.topic)
            messages.append(InputMessage(int(log_ns), kinds[conn.topic],
                                         stamp_to_s(msg.header.stamp), msg))
    except BagEvalError:
        raise
    except Exception as err:  # noqa: BLE001 - a truncated or corrupt file becomes one line
        detail = " ".join(str(err).split()) or type(err).__name__
        raise BagEvalError(f"{path} is truncated or corrupt after {len(messages)} input messages "
                           f"({detail}); it holds {_describe_topics(topics)}") from err
    if not messages:
        raise BagEvalError(f"{path} has no readable input messages; it holds {_describe_topics(topics)}")
    inputs = BagInputs(messages, selection, topics, storage, messages[0].log_time_ns,
                       messages[-1].log_time_ns, notes=list(selection.notes))
    _check_stamp_base(inputs)
    return inputs


def _storage_of(path: Path) -> str:
    try:
        meta = yaml.safe_load((path / "metadata.yaml").read_text())
        return str(meta["rosbag2_bagfile_information"]["storage_identifier"])
    except Exception:  # noqa: BLE001 - only decorates messages
        return "unknown storage"


def _check_stamp_base(inputs: BagInputs) -> None:
    """Use receive times as stamps where the header stamps are in another time base."""
    offsets = np.array([m.log_time_ns * 1e-9 - m.stamp_s for m in inputs.messages[:200]])
    offset = float(np.median(offsets))
    if abs(offset) > _STAMP_OFFSET_LIMIT_S:
        inputs.stamps_from_receive_time = True
        inputs.notes.append(
            f"header stamps are {offset:.3f} s {'behind' if offset > 0 else 'ahead of'} the bag's "
            "receive times (another clock); stamps taken from the receive times"
        )
        inputs.messages = [InputMessage(m.log_time_ns, m.kind, m.log_time_ns * 1e-9, m.msg)
                           for m in inputs.messages]


# --- results ----------------------------------------------------------------------------
@dataclass
class ResultLog:
    """
    Every step's outputs, for the CSV, the summary and the plots.

    Rows are appended with :meth:`add` (from a StepResult) or :meth:`add_row`
    (from a node's snapshot messages); the arrays are built by :meth:`arrays`.
    """

    wheel_names: list[str]
    time_s: list[float] = field(default_factory=list)
    model_time_s: list[float] = field(default_factory=list)
    tables: list[NDArray] = field(default_factory=list)
    vehicle: list[NDArray] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    stale: list[bool] = field(default_factory=list)

    def add(self, time_s: float, result: StepResult, pose: tuple[float, float, float] | None,
            stale: bool) -> None:
        """Append one step of the model (time relative to the start) [s]."""
        self.add_row(time_s, result.time_s, result.wheel_table(), result.vehicle_row(), pose, stale)

    def add_row(self, time_s: float, model_time_s: float, table: NDArray, vehicle: NDArray,
                pose: tuple[float, float, float] | None, stale: bool) -> None:
        """Append one step given as a wheel table (WHEEL_FIELDS columns) and a vehicle row."""
        self.time_s.append(float(time_s))
        self.model_time_s.append(float(model_time_s))
        self.tables.append(np.asarray(table, dtype=np.float64))
        self.vehicle.append(np.asarray(vehicle, dtype=np.float64))
        self.x_m.append(math.nan if pose is None else float(pose[0]))
        self.y_m.append(math.nan if pose is None else float(pose[1]))
        self.stale.append(bool(stale))

    def __len__(self) -> int:
        return len(self.time_s)

    def arrays(self) -> dict[str, NDArray]:
        """``time_s``, ``model_time_s``, ``x_m``, ``y_m``, ``stale`` (steps), ``table`` (steps x
        wheels x fields) and ``vehicle`` (steps x VEHICLE_FIELDS)."""
        n_wheels = len(self.wheel_names)
        return {
            "time_s": np.asarray(self.time_s, dtype=float),
            "model_time_s": np.asarray(self.model_time_s, dtype=float),
            "x_m": np.asarray(self.x_m, dtype=float),
            "y_m": np.asarray(self.y_m, dtype=float),
            "stale": np.asarray(self.stale, dtype=bool),
            "table": (np.stack(self.tables) if self.tables
                      else np.zeros((0, n_wheels, len(WHEEL_FIELDS)))),
            "vehicle": (np.stack(self.vehicle) if self.vehicle
                        else np.zeros((0, len(VEHICLE_FIELDS)))),
        }


def _field(table: NDArray, name: str) -> NDArray:
    return table[:, :, WHEEL_FIELDS.index(name)]


def mechanism_energy_j(log: ResultLog) -> NDArray:
    """
    Cumulative energy per step, wheel and mechanism (steps x wheels x MECHANISMS) [J].

    The model integrates each step's power over its step length; the step lengths
    are the increments of model time, which stands still on stale steps.
    """
    a = log.arrays()
    tau = a["model_time_s"]
    dt = np.diff(np.concatenate(([0.0], tau)))
    # A model reset starts model time again from zero.
    dt = np.where(dt < 0.0, tau, dt)
    powers = np.stack([_field(a["table"], f) for f in _POWER_FIELDS], axis=-1)
    return np.cumsum(powers * dt[:, None, None], axis=0)


def _path_length_m(x: NDArray, y: NDArray) -> float:
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return 0.0
    step = np.hypot(np.diff(x[ok]), np.diff(y[ok]))
    return float(step[step < _PATH_JUMP_M].sum())


def _r(value: float, digits: int = 6) -> float | None:
    """A JSON-safe rounded float (None for NaN or inf)."""
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def summarize(log: ResultLog, *, duration_s: float, rate_hz: float,
              rejections: dict[str, int] | None = None,
              extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """
    The summary of a run: distance, duration, energy, power, sinkage, slide-out margin.

    Parameters
    ----------
    log : ResultLog
        Every step.
    duration_s : float
        Span of the inputs [s].
    rate_hz : float
        Step rate [Hz].
    rejections : dict, optional
        Rejected input messages by kind.
    extra : dict, optional
        Further keys (topics used, notes), copied in.

    Returns
    -------
    dict
        JSON-ready; energies in J, powers in W, lengths in m.
    """
    a = log.arrays()
    table = a["table"]
    names = log.wheel_names
    live = ~a["stale"]
    energy = mechanism_energy_j(log)
    final = energy[-1] if len(energy) else np.zeros((len(names), len(MECHANISMS)))
    total_power = a["vehicle"][:, VEHICLE_FIELDS.index("total_power_w")] if len(a["vehicle"]) else np.zeros(0)
    sinkage = _field(table, "sinkage_m") if len(table) else np.zeros((0, len(names)))
    margin = a["vehicle"][live, VEHICLE_FIELDS.index("slide_out_margin")] if live.any() else np.zeros(0)
    distance = _path_length_m(a["x_m"], a["y_m"])
    total_energy = float(final.sum())
    per_wheel = {}
    for w, name in enumerate(names):
        wheel_power = _field(table, "power_w")[:, w] if len(table) else np.zeros(0)
        per_wheel[name] = {
            "energy_j": _r(final[w].sum(), 3),
            "energy_by_mechanism_j": {m: _r(final[w, k], 3) for k, m in enumerate(MECHANISMS)},
            "peak_power_w": _r(wheel_power.max() if len(wheel_power) else 0.0, 3),
            "mean_power_w": _r(wheel_power.mean() if len(wheel_power) else 0.0, 3),
            "mean_power_by_mechanism_w": {
                m: _r(_field(table, f)[:, w].mean() if len(table) else 0.0, 3)
                for m, f in zip(MECHANISMS, _POWER_FIELDS)
            },
            "max_sinkage_m": _r(sinkage[:, w].max() if len(sinkage) else 0.0, 6),
            "final_sinkage_m": _r(sinkage[-1, w] if len(sinkage) else 0.0, 6),
        }
    summary: dict[str, Any] = {
        "duration_s": _r(duration_s, 6),
        "distance_m": _r(distance, 4),
        "steps": len(log),
        "stale_steps": int((~live).sum()),
        "rate_hz": _r(rate_hz, 6),
        "wheels": names,
        "mechanisms": list(MECHANISMS),
        "energy_j": _r(total_energy, 3),
        "energy_by_mechanism_j": {m: _r(final[:, k].sum(), 3) for k, m in enumerate(MECHANISMS)},
        "energy_per_distance_j_m": _r(total_energy / distance, 4) if distance > 0.0 else None,
        "peak_power_w": _r(total_power.max() if len(total_power) else 0.0, 3),
        "mean_power_w": _r(total_power.mean() if len(total_power) else 0.0, 3),
        "max_sinkage_m": _r(sinkage.max() if sinkage.size else 0.0, 6),
        "min_slide_out_margin": _r(margin.min(), 6) if len(margin) else None,
        "per_wheel": per_wheel,
        "input_rejections": dict(sorted((rejections or {}).items())),
    }
    summary.update(extra or {})
    return summary


def write_wheels_csv(path: str | Path, log: ResultLog) -> Path:
    """
    Write ``wheels.csv``: one row per wheel per step, columns ``time_s, wheel`` + :data:`CSV_COLUMNS`.

    Values are written with 9 significant digits; time with microseconds.
    """
    path = Path(path)
    a = log.arrays()
    order = [WHEEL_FIELDS.index(c) for c in CSV_COLUMNS]
    lines = ["time_s,wheel," + ",".join(CSV_COLUMNS)]
    for t, table in zip(a["time_s"], a["table"]):
        stamp = f"{t:.6f}"
        for name, row in zip(log.wheel_names, table[:, order]):
            lines.append(stamp + "," + name + "," + ",".join(f"{v:.9g}" for v in row))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_plots(out_dir: str | Path, log: ResultLog, rut_columns: dict[str, NDArray] | None,
                resolution_m: float, *, title: str = "") -> list[Path]:
    """
    Draw sinkage.png, power.png, energy.png and rut_map.png into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Existing folder.
    log : ResultLog
        Every step.
    rut_columns : dict, optional
        Soil columns (``x_m``, ``y_m``, ``rut_depth_m``) for the map.
    resolution_m : float
        Soil column size [m].
    title : str, default ""
        Prefix of the figure titles (e.g. the bag name).

    Returns
    -------
    list of Path
    """
    from terrain_soil.report import plots

    out = Path(out_dir)
    a = log.arrays()
    t = a["time_s"]
    table = a["table"]
    energy = mechanism_energy_j(log)
    power_by_mechanism = {m: _field(table, f).sum(axis=1) for m, f in zip(MECHANISMS, _POWER_FIELDS)}
    energy_by_mechanism = {m: energy[:, :, k].sum(axis=1) for k, m in enumerate(MECHANISMS)}
    columns = rut_columns or {"x_m": np.zeros(0), "y_m": np.zeros(0), "rut_depth_m": np.zeros(0)}
    prefix = f"{title}: " if title else ""
    return [
        plots.plot_eval_sinkage(out / "sinkage.png", t, log.wheel_names, _field(table, "sinkage_m"),
                                title=prefix + "sinkage per wheel"),
        plots.plot_eval_power(out / "power.png", t, power_by_mechanism,
                              title=prefix + "vehicle power by mechanism"),
        plots.plot_eval_energy(out / "energy.png", t, energy_by_mechanism,
                               title=prefix + "cumulative energy"),
        plots.plot_eval_rut_map(out / "rut_map.png", columns["x_m"], columns["y_m"],
                                columns["rut_depth_m"], resolution_m, a["x_m"], a["y_m"],
                                title=prefix + "rut depth and vehicle path"),
    ]


def log_from_output_messages(wheel_names: Sequence[str], snapshots: Sequence[tuple[int, Any]],
                             totals: Sequence[tuple[int, Any]], *, start_ns: int | None = None,
                             poses: Sequence[tuple[int, float, float]] = ()) -> ResultLog:
    """
    A :class:`ResultLog` from a node's snapshot and vehicle-totals messages.

    Parameters
    ----------
    wheel_names : sequence of str
        Expected wheel order (checked against the snapshot's layout).
    snapshots, totals : sequence of (int, message)
        ``(receive time [ns], Float64MultiArray)`` in arrival order, one pair per tick.
    start_ns : int, optional
        Time zero of the log; the first snapshot's when omitted [ns].
    poses : sequence of (int, float, float)
        ``(time [ns], x [m], y [m])`` of the vehicle, in time order, for the path.

    Returns
    -------
    ResultLog
        Stale ticks (zero results) are recognised by their zero normal force.

    Raises
    ------
    BagEvalError
        When the snapshot layout does not match ``wheel_names`` and WHEEL_FIELDS.
    """
    log = ResultLog(list(wheel_names))
    if not snapshots:
        return log
    expected = ("wheel=" + ",".join(wheel_names), "field=" + ",".join(WHEEL_FIELDS))
    labels = tuple(d.label for d in snapshots[0][1].layout.dim)
    if labels != expected:
        raise BagEvalError(f"snapshot layout {labels} does not match the parameters' wheels {expected}")
    t0 = snapshots[0][0] if start_ns is None else start_ns
    pose_t = np.array([p[0] for p in poses], dtype=np.int64)
    n, f = len(wheel_names), len(WHEEL_FIELDS)
    fz = WHEEL_FIELDS.index("force_z_n")
    for (t_ns, snap), (_, tot) in zip(snapshots, totals):
        data = np.asarray(snap.data, dtype=float)
        table = data[1:1 + n * f].reshape(n, f)
        pose = None
        if len(pose_t):
            k = int(np.searchsorted(pose_t, t_ns, side="right")) - 1
            if k >= 0:
                pose = (poses[k][1], poses[k][2], 0.0)
        log.add_row((t_ns - t0) * 1e-9, data[0], table, np.asarray(tot.data, dtype=float)[1:],
                    pose, bool(np.all(table[:, fz] == 0.0)))
    return log


# --- writing bags ----------------------------------------------------------------------
def _fresh_bag_path(path: Path) -> Path:
    """An output bag folder ready for the rosbags Writer (a previous one of ours is removed)."""
    if path.exists():
        if not (path / "metadata.yaml").is_file():
            raise BagEvalError(f"{path} exists and is not a bag this tool wrote; remove it or choose "
                               "another --out")
        shutil.rmtree(path)
    return path


class OutputBagWriter:
    """
    A rosbag2 (MCAP) with the node's output topics, from model results or serialized messages.

    Parameters
    ----------
    path : str or Path
        Bag folder to create; a previous bag there is replaced.
    params : TerrainParams
        Wheel names and output rates.
    typestore : Typestore, optional
        Message definitions; ROS 2 Jazzy's when omitted.
    topic_config : dict, optional
        Parsed ``msg_config/topics.yaml``.
    """

    def __init__(self, path: str | Path, params: TerrainParams, *, typestore: Typestore | None = None,
                 topic_config: dict[str, Any] | None = None) -> None:
        self.path = _fresh_bag_path(Path(path))
        self.typestore = typestore or jazzy_typestore()
        self.types = message_types(self.typestore)
        cfg = topic_config or load_topic_config()
        outputs = cfg["outputs"]
        self._outputs = outputs
        frames = cfg["frames"]
        self.wheel_names = params.wheel_names
        self.world_frame = frames["world"]
        self.wheel_frames = [frames["wheel"].format(wheel=w) for w in self.wheel_names]
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, Any] = {}
        self.wrench_topics = [outputs["wheel_wrench"]["topic"].format(wheel=w) for w in self.wheel_names]
        self.topics = {
            "layout": (outputs["layout"]["topic"], outputs["layout"]["type"]),
            "wheel_snapshot": (outputs["wheel_snapshot"]["topic"], outputs["wheel_snapshot"]["type"]),
            "vehicle_totals": (outputs["vehicle_totals"]["topic"], outputs["vehicle_totals"]["type"]),
            "soil_map": (outputs["soil_map"]["topic"], outputs["soil_map"]["type"]),
        }
        for key, (topic, msgtype) in self.topics.items():
            self._conns[topic] = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
        for topic in self.wrench_topics:
            self._conns[topic] = self._writer.add_connection(topic, outputs["wheel_wrench"]["type"],
                                                             typestore=self.typestore)
        self._msgtypes = {topic: conn.msgtype for topic, conn in self._conns.items()}

    def write_raw(self, topic: str, time_ns: int, data: bytes) -> None:
        """Write one serialized (CDR) message of an output topic at ``time_ns``."""
        self._writer.write(self._conns[topic], int(time_ns), data)

    def write_msg(self, topic: str, time_ns: int, msg: Any) -> None:
        """Serialize a typestore message and write it."""
        self.write_raw(topic, time_ns, self.typestore.serialize_cdr(msg, self._msgtypes[topic]))

    def write_layout(self, time_ns: int) -> None:
        """The layout description (YAML text) of the snapshot and totals topics."""
        text = layout_yaml(self.wheel_names, self._outputs)
        self.write_msg(self.topics["layout"][0], time_ns, self.types.String(data=text))

    def write_step(self, time_ns: int, result: StepResult, *, wrench_wheels: Iterable[int]) -> None:
        """The snapshot and totals of one step, and the wrenches of ``wrench_wheels``."""
        self.write_rows(time_ns, result.time_s, result.wheel_table(), result.vehicle_row(),
                        wrench_wheels=wrench_wheels)

    def write_rows(self, time_ns: int, model_time_s: float, table: NDArray, vehicle_row: NDArray, *,
                   wrench_wheels: Iterable[int]) -> None:
        """:meth:`write_step` from a step's wheel table and vehicle row."""
        stamp_s = time_ns * 1e-9
        for k in wrench_wheels:
            self.write_msg(self.wrench_topics[k], time_ns, wheel_wrench_msg(
                self.types, table, k, stamp_s, self.wheel_frames[k]))
        self.write_msg(self.topics["wheel_snapshot"][0], time_ns,
                       wheel_snapshot_msg(self.types, model_time_s, self.wheel_names, table))
        self.write_msg(self.topics["vehicle_totals"][0], time_ns,
                       vehicle_totals_msg(self.types, model_time_s, vehicle_row))

    def write_map(self, time_ns: int, msg: Any) -> None:
        """A soil-map PointCloud2 (:class:`SoilMapJob`, as the node sends it)."""
        self.write_msg(self.topics["soil_map"][0], time_ns, msg)

    def close(self) -> None:
        """Finish the bag (index and metadata.yaml)."""
        self._writer.close()

    def abort(self) -> None:
        """Drop the bag after an error."""
        self._writer.abort()


class BackgroundBagWriter:
    """
    An :class:`OutputBagWriter` in a child process, so that serializing and writing
    the output messages (rosbags is pure Python) runs on the other core while this
    one steps the model.

    Steps are sent to the child in batches of ``batch_steps`` rows of arrays;
    the child builds and writes exactly the messages :meth:`OutputBagWriter.write_rows`
    writes, in the same order, so the bag is byte-identical to a synchronous one.
    An error in the child comes back as a :class:`BagEvalError` at the next batch or
    at :meth:`close`.
    """

    def __init__(self, path: str | Path, params: TerrainParams, *, batch_steps: int = 16) -> None:
        self.path = _fresh_bag_path(Path(path))
        self.typestore = jazzy_typestore()
        self.types = message_types(self.typestore)
        cfg = load_topic_config()
        self._map_topic = cfg["outputs"]["soil_map"]["topic"]
        self.world_frame = cfg["frames"]["world"]
        n = len(params.wheel_names)
        self._batch = batch_steps
        self._time_ns = np.zeros(batch_steps, dtype=np.int64)
        # Which wheels' wrenches go out at each step.
        self._wrench_mask = np.zeros((batch_steps, n), dtype=bool)
        self._model_time_s = np.zeros(batch_steps)
        self._tables = np.zeros((batch_steps, n, len(WHEEL_FIELDS)))
        self._vehicle = np.zeros((batch_steps, len(VEHICLE_FIELDS)))
        self._pending = 0
        # fork: the child starts at once with the imported modules and the typestore.
        ctx = multiprocessing.get_context("fork")
        self._conn, child_conn = ctx.Pipe()
        self._process = ctx.Process(target=_bag_writer_child, name="terrain-soil-bag-writer",
                                    args=(child_conn, self.path, params, self.typestore), daemon=True)
        self._process.start()
        child_conn.close()

    def _expect(self, word: str) -> None:
        """Wait for the child's reply; anything but ``word`` is its error."""
        try:
            reply = self._conn.recv()
        except (EOFError, OSError):
            reply = ("error", f"the writer process ended (exit code {self._process.exitcode})")
        if reply[0] != word:
            self._stop()
            raise BagEvalError(f"writing the output bag {self.path} failed: {reply[1]}")

    def _send(self, item: tuple[Any, ...]) -> None:
        try:
            self._conn.send(item)
        except (BrokenPipeError, OSError):
            # The child stopped on an error: its reason is waiting in the pipe.
            self._expect("closed")

    def _flush(self) -> None:
        k = self._pending
        if k:
            self._send(("steps", self._time_ns[:k].copy(), self._model_time_s[:k].copy(),
                        self._tables[:k].copy(), self._vehicle[:k].copy(), self._wrench_mask[:k].copy()))
            self._pending = 0

    def write_layout(self, time_ns: int) -> None:
        """See :meth:`OutputBagWriter.write_layout`."""
        self._send(("layout", int(time_ns)))

    def write_step(self, time_ns: int, result: StepResult, *, wrench_wheels: Iterable[int]) -> None:
        """See :meth:`OutputBagWriter.write_step`; batched."""
        self.write_rows(time_ns, result.time_s, result.wheel_table(), result.vehicle_row(),
                        wrench_wheels=wrench_wheels)

    def write_rows(self, time_ns: int, model_time_s: float, table: NDArray, vehicle_row: NDArray, *,
                   wrench_wheels: Iterable[int]) -> None:
        """See :meth:`OutputBagWriter.write_rows`; batched."""
        k = self._pending
        self._time_ns[k] = time_ns
        self._model_time_s[k] = model_time_s
        self._tables[k] = table
        self._vehicle[k] = vehicle_row
        self._wrench_mask[k] = False
        self._wrench_mask[k, list(wrench_wheels)] = True
        self._pending = k + 1
        if self._pending == self._batch:
            self._flush()

    def write_map(self, time_ns: int, msg: Any) -> None:
        """See :meth:`OutputBagWriter.write_map`; serialized here, written in order."""
        self._flush()
        self._send(("raw", self._map_topic, int(time_ns),
                    bytes(self.typestore.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))))

    def close(self) -> None:
        """Write what is pending, finish the bag and wait for the child."""
        self._flush()
        self._send(("close",))
        self._expect("closed")
        self._stop()

    def abort(self) -> None:
        """Drop the bag after an error (or an interrupt)."""
        try:
            self._conn.send(("abort",))
        except (BrokenPipeError, OSError):
            pass
        self._stop()

    def _stop(self) -> None:
        self._process.join(timeout=10.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._conn.close()


def _bag_writer_child(conn: Any, path: Path, params: TerrainParams, typestore: Typestore) -> None:
    """The child of :class:`BackgroundBagWriter`: runs its commands until close or abort."""
    # An interrupt reaches the whole process group: the parent decides (abort).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        writer = OutputBagWriter(path, params, typestore=typestore)
    except Exception as err:  # noqa: BLE001 - reported to the parent in one line
        conn.send(("error", f"{type(err).__name__}: {err}"))
        return
    try:
        while True:
            item = conn.recv()
            kind = item[0]
            if kind == "steps":
                for t_ns, model_t, table, vehicle, mask in zip(*item[1:]):
                    wheels = np.flatnonzero(mask).tolist()
                    writer.write_rows(int(t_ns), float(model_t), table, vehicle, wrench_wheels=wheels)
            elif kind == "raw":
                writer.write_raw(item[1], item[2], item[3])
            elif kind == "layout":
                writer.write_layout(item[1])
            elif kind == "close":
                writer.close()
                conn.send(("closed",))
                return
            else:
                writer.abort()
                return
    except EOFError:
        writer.abort()
    except Exception as err:  # noqa: BLE001 - reported to the parent in one line
        writer.abort()
        try:
            conn.send(("error", f"{type(err).__name__}: {err}"))
        except OSError:
            pass


def write_input_bag(path: str | Path, samples: Iterable[Any], params: TerrainParams, *,
                    storage: str = "mcap", joint_topic: str = "/joint_states",
                    odom_topic: str | None = "/odom", odom_pose: str = "full",
                    pose_topic: str = "", pose_origin_xy_m: tuple[float, float] = (0.0, 0.0),
                    extra_joint_names: Sequence[str] = (), typestore: Typestore | None = None) -> Path:
    """
    Write a drive (scenario samples) as the input bag a simulator would record.

    Parameters
    ----------
    path : str or Path
        Bag folder to create (must not exist).
    samples : iterable of terrain_soil.demo.scenarios.Sample
        The drive.
    params : TerrainParams
        Joint names of the wheels.
    storage : {"mcap", "sqlite3"}
        rosbag2 storage plugin.
    joint_topic : str, default "/joint_states"
        JointState topic.
    odom_topic : str or None, default "/odom"
        Odometry topic; None writes no odometry.
    odom_pose : {"full", "zero", "frozen"}
        The odometry pose: the true one, all zero, or frozen at the first sample
        (the twist is always the true one).
    pose_topic : str, default ""
        Also write the pose as PoseStamped on this topic ('' for none).
    pose_origin_xy_m : (float, float)
        Added to that pose (e.g. a UTM origin) [m].
    extra_joint_names : sequence of str
        Non-wheel joints to put into every JointState (position and velocity 0).
    typestore : Typestore, optional
        Message definitions; ROS 2 Jazzy's when omitted.

    Returns
    -------
    Path
    """
    plugins = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
    if storage not in plugins:
        raise BagEvalError(f"storage must be mcap or sqlite3, got {storage!r}")
    if odom_pose not in ("full", "zero", "frozen"):
        raise BagEvalError(f"odom_pose must be full, zero or frozen, got {odom_pose!r}")
    path = Path(path)
    ts = typestore or jazzy_typestore()
    T = ts.types
    joints = list(extra_joint_names) + list(params["vehicle.spin_joint_names"])
    n_extra = len(extra_joint_names)
    with Writer(path, version=9, storage_plugin=plugins[storage]) as writer:
        c_joint = writer.add_connection(joint_topic, JOINT_STATE_TYPE, typestore=ts)
        c_odom = writer.add_connection(odom_topic, ODOMETRY_TYPE, typestore=ts) if odom_topic else None
        c_pose = writer.add_connection(pose_topic, POSE_TYPE, typestore=ts) if pose_topic else None
        frozen: tuple[float, float, float] | None = None
        for s in samples:
            sec, nsec = s_to_stamp(s.time_s)
            t_ns = sec * 1_000_000_000 + nsec

            def header(frame: str) -> Any:
                return T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame)

            def pose_msg(x: float, y: float, yaw: float) -> Any:
                return T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](
                        x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw)))

            js = T[JOINT_STATE_TYPE](
                header=header("base_link"), name=joints,
                position=np.concatenate((np.zeros(n_extra), s.wheel_angle_rad)),
                velocity=np.concatenate((np.zeros(n_extra), s.spin_rad_s)),
                effort=np.zeros(0))
            writer.write(c_joint, t_ns, ts.serialize_cdr(js, JOINT_STATE_TYPE))
            if c_pose is not None:
                ps = T[POSE_TYPE](header=header("utm"), pose=pose_msg(
                    s.x_m + pose_origin_xy_m[0], s.y_m + pose_origin_xy_m[1], s.yaw_rad))
                writer.write(c_pose, t_ns, ts.serialize_cdr(ps, POSE_TYPE))
            if c_odom is not None:
                if odom_pose == "zero":
                    pose = (0.0, 0.0, 0.0)
                elif odom_pose == "frozen":
                    frozen = frozen or (s.x_m, s.y_m, s.yaw_rad)
                    pose = frozen
                else:
                    pose = (s.x_m, s.y_m, s.yaw_rad)
                vec = T["geometry_msgs/msg/Vector3"]
                odom = T[ODOMETRY_TYPE](
                    header=header("odom"), child_frame_id="base_link",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose_msg(*pose),
                                                                   covariance=np.zeros(36)),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=T["geometry_msgs/msg/Twist"](
                            linear=vec(x=s.vx_m_s, y=0.0, z=0.0),
                            angular=vec(x=0.0, y=0.0, z=s.yaw_rate_rad_s)),
                        covariance=np.zeros(36)))
                writer.write(c_odom, t_ns, ts.serialize_cdr(odom, ODOMETRY_TYPE))
    return path


# --- the evaluation -------------------------------------------------------------------
@dataclass
class EvalResult:
    """What :func:`evaluate_bag` produced."""

    log: ResultLog
    summary: dict[str, Any]
    files: list[Path]
    wall_time_s: float
    steps: int
    bag_duration_s: float

    @property
    def ms_per_step(self) -> float:
        """Wall time per step of reading, stepping and writing [ms]."""
        return 1e3 * self.wall_time_s / max(self.steps, 1)

    @property
    def real_time_factor(self) -> float:
        """Bag time over wall time [-]."""
        return self.bag_duration_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


class _Progress:
    """A one-line progress bar on a terminal's stderr; silent otherwise."""

    def __init__(self, total: int, stream: TextIO | None) -> None:
        self.total = max(total, 1)
        self.stream = stream if stream is not None and stream.isatty() else None
        self._shown = -1

    def update(self, done: int) -> None:
        if self.stream is None:
            return
        permille = 1000 * done // self.total
        if permille == self._shown:
            return
        self._shown = permille
        filled = 30 * done // self.total
        self.stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {permille / 10:5.1f}% "
                          f"{done}/{self.total} steps")
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None:
            self.stream.write("\n")
            self.stream.flush()


def _check_wheel_joints(inputs: BagInputs, params: TerrainParams) -> None:
    """Refuse a bag whose JointState names none of the parameters' wheel spin joints."""
    seen: dict[str, None] = {}
    for item in inputs.messages:
        if item.kind == "joint":
            seen.update(dict.fromkeys(item.msg.name))
    wanted = list(params["vehicle.spin_joint_names"])
    if not set(wanted) & set(seen):
        raise BagEvalError(
            f"{inputs.selection.joint_topic} has none of the parameters' wheel joints "
            f"({', '.join(wanted)}); its joints are {', '.join(seen) or 'none'}; list them in "
            "vehicle.spin_joint_names of the parameters file")


def _feed(tracker: InputTracker, item: InputMessage) -> str | Rejection:
    if item.kind == "joint":
        return tracker.add_joint_state(item.msg, item.stamp_s)
    if item.kind == "odom":
        return tracker.add_odometry(item.msg, item.stamp_s)
    return tracker.add_pose(item.msg, item.stamp_s)


def evaluate_bag(bag: str | Path, params: TerrainParams, out_dir: str | Path, *,
                 rate_hz: float | None = None, joint_topic: str | None = None,
                 odom_topic: str | None = None, pose_topic: str | None = None,
                 progress: TextIO | None = None, plots: bool = True) -> EvalResult:
    """
    Evaluate a bag and write every output into ``out_dir``.

    Parameters
    ----------
    bag : str or Path
        rosbag2 folder.
    params : TerrainParams
        Vehicle, soil, grid and rates.
    out_dir : str or Path
        Output folder (created).
    rate_hz : float, optional
        Step rate; ``update_rate_hz`` of the parameters when omitted [Hz].
    joint_topic, odom_topic, pose_topic : str, optional
        Input topics (see :func:`select_topics`).
    progress : TextIO, optional
        Stream for the progress bar, drawn only when it is a terminal.
    plots : bool, default True
        Draw the PNG figures.

    Returns
    -------
    EvalResult

    Raises
    ------
    BagEvalError
        For a bag or option that cannot be evaluated.
    """
    rate = float(params["update_rate_hz"] if rate_hz is None else rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise BagEvalError(f"--rate-hz must be a positive number, got {rate_hz!r}")
    wall0 = time.perf_counter()
    inputs = read_inputs(bag, joint_topic=joint_topic, odom_topic=odom_topic, pose_topic=pose_topic)
    _check_wheel_joints(inputs, params)
    start_ns, end_ns = inputs.start_ns, inputs.end_ns
    step_ns = 1e9 / rate
    n_steps = int((end_ns - start_ns) // step_ns)
    if n_steps == 0:
        raise BagEvalError(f"{bag} spans {(end_ns - start_ns) * 1e-9:.3f} s of inputs, less than one "
                           f"step at {rate:g} Hz")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = TerrainModel(params)
    tracker = InputTracker(params, max_speed_m_s=params["max_plausible_speed_m_s"])
    log = ResultLog(params.wheel_names)
    # The output bag is written in a forked child where the platform can fork.
    writer_class = (BackgroundBagWriter if "fork" in multiprocessing.get_all_start_methods()
                    else OutputBagWriter)
    writer = writer_class(out / OUTPUT_BAG_NAME, params)
    # Output dividers and the tick counter as in the node: wrenches and map on every n-th tick.
    wrench_every = output_divider(rate, params["wrench_rate_hz"])
    n_wheels = len(params.wheel_names)
    map_every = output_divider(rate, params["map_rate_hz"])
    stale_timeout = params["stale_input_timeout_s"]
    bar = _Progress(n_steps, progress)
    resets = 0
    model_errors = 0
    try:
        writer.write_layout(start_ns)
        k_msg = 0
        messages = inputs.messages
        for k in range(1, n_steps + 1):
            now_ns = start_ns + int(round(k * step_ns))
            # Every message received up to this tick is taken first, as the node's executor would.
            while k_msg < len(messages) and messages[k_msg].log_time_ns <= now_ns:
                if _feed(tracker, messages[k_msg]) == "reset":
                    model.reset()
                    resets += 1
                k_msg += 1
            now_s = now_ns * 1e-9
            result, stale, error = step_or_zero(model, tracker, now_s, 1.0 / rate,
                                                           stale_timeout)
            model_errors += error is not None
            pose = tracker.vehicle_pose()
            log.add((now_ns - start_ns) * 1e-9, result, pose, stale)
            writer.write_step(now_ns, result, wrench_wheels=wrench_wheels(
                k - 1, n_wheels, wrench_every))
            if pose is not None and (k - 1) % map_every == 0:
                job = SoilMapJob(model, (pose[0], pose[1]), params["map_radius_m"],
                                            now_ns * 1e-9, writer.world_frame)
                writer.write_map(now_ns, job.advance(writer.types))
            bar.update(k)
        writer.close()
    except BaseException:
        writer.abort()
        raise
    finally:
        bar.close()
    wall_loop = time.perf_counter() - wall0
    duration_s = (end_ns - start_ns) * 1e-9
    if tracker.ignored_joints:
        ignored = ", ".join(sorted(tracker.ignored_joints))
        inputs.notes.append(f"joint states: ignored non-wheel joints {ignored}")
    if tracker.integrating_twist:
        inputs.notes.append("odometry: pose is zero or frozen; integrated the twist")
    if all(log.stale):
        inputs.notes.append(f"every step had stale or missing inputs (older than {stale_timeout:g} s): "
                            "zero forces throughout; check the bag's stamps")
    if tracker.counts:
        counted = ", ".join(f"{kind} {n}" for kind, n in sorted(tracker.counts.items()))
        inputs.notes.append(f"input rejections: {counted}")
    missing = tracker.missing_wheels()
    if missing:
        inputs.notes.append(f"joint states: no spin joint seen for {', '.join(missing)}")
    extra = {
        "bag": Path(bag).name,
        "storage": inputs.storage,
        "topics": {"joint_states": inputs.selection.joint_topic, "odometry": inputs.selection.odom_topic,
                   "pose": inputs.selection.pose_topic},
        "integrated_twist": bool(tracker.integrating_twist),
        "stamps_from_receive_time": inputs.stamps_from_receive_time,
        "ignored_joints": sorted(tracker.ignored_joints),
        "model_resets": resets,
        "model_errors": model_errors,
        "notes": inputs.notes,
    }
    summary = summarize(log, duration_s=duration_s, rate_hz=rate, rejections=tracker.counts, extra=extra)
    files = write_outputs(out, log, summary, model if plots else None, title=Path(bag).name)
    files.insert(0, out / OUTPUT_BAG_NAME)
    return EvalResult(log, summary, files, wall_loop, n_steps, duration_s)


def final_rut_columns(model: TerrainModel) -> dict[str, NDArray]:
    """The soil columns at the end of a run, relaxed to the model time."""
    return model.grid.columns(now_s=model.time_s, time_constant_s=model.params["soil.time_constant_s"])


def write_outputs(out_dir: Path, log: ResultLog, summary: dict[str, Any], model: TerrainModel | None,
                  *, title: str = "", rut_columns: dict[str, NDArray] | None = None,
                  resolution_m: float | None = None) -> list[Path]:
    """
    Write wheels.csv, summary.json and (with a model or rut columns) the plots.

    Parameters
    ----------
    out_dir : Path
        Existing folder.
    log : ResultLog
        Every step.
    summary : dict
        From :func:`summarize`.
    model : TerrainModel, optional
        Gives the rut map; without it and without ``rut_columns`` no plots are drawn.
    title : str, default ""
        Figure title prefix.
    rut_columns : dict, optional
        Soil columns for the map when there is no model (the demo's soil-map points).
    resolution_m : float, optional
        Column size of ``rut_columns`` [m].

    Returns
    -------
    list of Path
    """
    files = [write_wheels_csv(out_dir / "wheels.csv", log)]
    summary_path = out_dir / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2, sort_keys=False, allow_nan=False) + "\n")
    files.append(summary_path)
    if model is not None:
        rut_columns = final_rut_columns(model)
        resolution_m = model.grid.resolution_m
    if rut_columns is not None and resolution_m is not None:
        files += write_plots(out_dir, log, rut_columns, resolution_m, title=title)
    return files


def format_wheel_table(summary: dict[str, Any]) -> str:
    """The per-wheel table of a summary: sinkage, energy and mean power by mechanism."""
    short = {"compaction": "compact", "longitudinal_bulldozing": "long.bull",
             "lateral_bulldozing": "lat.bull", "shear": "shear"}
    head = (f"{'wheel':<12}{'max sink mm':>12}{'energy kJ':>11}"
            + "".join(f"{short[m] + ' W':>13}" for m in MECHANISMS))
    lines = [head, "-" * len(head)]
    for name, w in summary["per_wheel"].items():
        lines.append(f"{name:<12}{1e3 * (w['max_sinkage_m'] or 0.0):>12.2f}"
                     f"{1e-3 * (w['energy_j'] or 0.0):>11.2f}"
                     + "".join(f"{w['mean_power_by_mechanism_w'][m] or 0.0:>13.1f}" for m in MECHANISMS))
    lines.append(f"{'vehicle':<12}{1e3 * (summary['max_sinkage_m'] or 0.0):>12.2f}"
                 f"{1e-3 * (summary['energy_j'] or 0.0):>11.2f}")
    return "\n".join(lines)


# --- command line -------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The ``terrain-soil-eval`` argument parser."""
    p = argparse.ArgumentParser(
        prog="terrain-soil-eval",
        description="Evaluate a recorded drive (rosbag2, MCAP or sqlite3) with the terrain model "
                    "and write an output bag, wheels.csv, summary.json and plots.")
    p.add_argument("bag", type=Path, help="rosbag2 folder (with metadata.yaml)")
    p.add_argument("--params", type=Path, required=True, help="ROS 2 parameters file (YAML)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--rate-hz", type=float, default=None,
                   help="model step rate in bag time [Hz] (default: the parameters' update_rate_hz)")
    p.add_argument("--joint-topic", default=None, help="sensor_msgs/msg/JointState topic")
    p.add_argument("--odom-topic", default=None, help="nav_msgs/msg/Odometry topic")
    p.add_argument("--pose-topic", default=None,
                   help="geometry_msgs/msg/PoseStamped topic that overrides the odometry pose "
                        "(e.g. UTM)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``terrain-soil-eval``; 0 on success, 2 for a bag or option it refuses."""
    args = build_parser().parse_args(argv)
    try:
        params = TerrainParams.from_yaml(args.params)
        result = evaluate_bag(args.bag, params, args.out, rate_hz=args.rate_hz,
                              joint_topic=args.joint_topic, odom_topic=args.odom_topic,
                              pose_topic=args.pose_topic, progress=sys.stderr,
                              plots=not args.no_plots)
    except (BagEvalError, ParamError) as err:
        print(f"terrain-soil-eval: error: {err}", file=sys.stderr)
        return EXIT_REFUSED
    for note in result.summary["notes"]:
        print(f"note: {note}", file=sys.stderr)
    s = result.summary
    print(f"{s['steps']} steps at {s['rate_hz']:g} Hz over {s['duration_s']:.2f} s of bag time, "
          f"{s['distance_m']:.2f} m driven, {1e-3 * s['energy_j']:.2f} kJ into the soil, "
          f"max sinkage {1e3 * s['max_sinkage_m']:.1f} mm")
    print(f"speed: {result.ms_per_step:.2f} ms per step (reading + stepping + writing), "
          f"real-time factor {result.real_time_factor:.2f}x")
    print(f"wrote {', '.join(p.name for p in result.files)} to {args.out}")
    return 0


def iter_messages(path: str | Path,
                  topics: Sequence[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """
    Every raw message of a bag in receive order: ``(topic, msgtype, log_time_ns, cdr_bytes)``.

    Used by :mod:`terrain_soil.ros.replay` to publish a bag as recorded.
    """
    path = Path(path)
    _check_bag_path(path)
    with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, log_ns, raw in reader.messages(connections=conns):
            yield conn.topic, conn.msgtype, int(log_ns), bytes(raw)


def bag_topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """``topic -> (message type, message count)`` of a bag, without reading its messages."""
    path = Path(path)
    _check_bag_path(path)
    try:
        with AnyReader([path], default_typestore=jazzy_typestore()) as reader:
            topics: dict[str, tuple[str, int]] = {}
            for conn in reader.connections:
                old = topics.get(conn.topic, (conn.msgtype, 0))
                topics[conn.topic] = (conn.msgtype, old[1] + conn.msgcount)
            return topics
    except Exception as err:  # noqa: BLE001 - any failure of a foreign file becomes one line
        raise BagEvalError(f"{path} cannot be opened as a rosbag2 ({err})") from err


def read_output_bag(path: str | Path) -> dict[str, list[tuple[int, Any]]]:
    """An output bag's messages by topic, deserialized: ``topic -> [(log_time_ns, msg)]``."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)], default_typestore=jazzy_typestore()) as reader:
        for conn, log_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append((int(log_ns), reader.deserialize(raw, conn.msgtype)))
    return out


if __name__ == "__main__":
    sys.exit(main())
