"""
Writing rosbag2 bags with rosbags: the node's output topics, and drives as input bags.

:class:`OutputBagWriter` writes the output topics (MCAP) with the
:mod:`terrain_soil.bridge.messages` builders from the rosbags typestore classes;
:class:`BackgroundBagWriter` runs it in a forked child so that serializing runs on
another core; :func:`write_input_bag` writes a scenario as a simulator would record it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
import math
import multiprocessing
from pathlib import Path
import shutil
import signal
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.store import Typestore
from terrain_soil.bag.errors import BagEvalError
from terrain_soil.bag.reader import JOINT_STATE_TYPE, ODOMETRY_TYPE, POSE_TYPE
from terrain_soil.bag.typestore import jazzy_typestore, message_types
from terrain_soil.bridge.input_messages import steer_joints
from terrain_soil.bridge.messages import (
    layout_yaml,
    s_to_stamp,
    vehicle_totals_msg,
    wheel_snapshot_msg,
    wheel_wrench_msg,
)
from terrain_soil.bridge.topics import load_topic_config, TopicConfig
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.results import StepResult, VEHICLE_FIELDS, WHEEL_FIELDS

__all__ = [
    'OUTPUT_BAG_NAME',
    'BackgroundBagWriter',
    'OutputBagWriter',
    'VehicleOutputs',
    'write_input_bag',
]

#: Folder of the output bag inside an output folder.
OUTPUT_BAG_NAME = 'outputs'


@dataclass(frozen=True)
class VehicleOutputs:
    """
    The output topics of one vehicle of a fleet: its topic config and wheel names.

    Attributes
    ----------
    topics : TopicConfig
        Its topics (:meth:`~terrain_soil.bridge.topics.TopicConfig.for_vehicle`).
    wheel_names : tuple of str
        Its wheels (or tracks), in the order of its rows.

    """

    topics: TopicConfig
    wheel_names: tuple[str, ...]


class _Lane:
    """One vehicle's output topics and wheels in the bag: where its rows go."""

    def __init__(self, cfg: TopicConfig, wheel_names: Sequence[str], offset: int) -> None:
        self.cfg = cfg
        self.wheel_names = list(wheel_names)
        self.wheels = range(offset, offset + len(self.wheel_names))
        self.wheel_frames = [cfg.wheel_frame_of(w) for w in self.wheel_names]
        self.wrench_topics = [cfg.wheel_wrench.name(wheel=w) for w in self.wheel_names]


def _lanes(
    params: TerrainParams, cfg: TopicConfig, vehicles: Sequence[VehicleOutputs] | None
) -> list[_Lane]:
    """Return the vehicles' lanes in row order; one of ``cfg`` and the params' wheels without."""
    given = vehicles or [VehicleOutputs(cfg, tuple(params.wheel_names))]
    lanes, offset = [], 0
    for vehicle in given:
        lanes.append(_Lane(vehicle.topics, vehicle.wheel_names, offset))
        offset += len(vehicle.wheel_names)
    return lanes


def _fresh_bag_path(path: Path) -> Path:
    """Make ``path`` ready for the rosbags Writer, removing a previous bag of ours there."""
    if path.exists():
        if not (path / 'metadata.yaml').is_file():
            raise BagEvalError(
                f'{path} exists and is not a bag this tool wrote; remove it or choose '
                'another --out'
            )
        shutil.rmtree(path)
    return path


class _StepWriter:
    """What both bag writers do with a step: its rows, through their ``write_rows``."""

    def write_fleet_step(
        self, time_ns: int, results: Sequence[StepResult], *, wrench_wheels: Iterable[int]
    ) -> None:
        """
        Write each vehicle's snapshot and totals of one step, in vehicle order.

        ``wrench_wheels`` index the wheels of all vehicles (the first vehicle's first).
        """
        self.write_rows(
            time_ns,
            np.array([r.time_s for r in results]),
            np.concatenate([r.wheel_table() for r in results]),
            np.stack([r.vehicle_row() for r in results]),
            wrench_wheels=wrench_wheels,
        )

    def write_step(
        self, time_ns: int, result: StepResult, *, wrench_wheels: Iterable[int]
    ) -> None:
        """Write the snapshot and totals of one step, and the wrenches of ``wrench_wheels``."""
        self.write_rows(
            time_ns,
            result.time_s,
            result.wheel_table(),
            result.vehicle_row(),
            wrench_wheels=wrench_wheels,
        )


class OutputBagWriter(_StepWriter):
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
    topic_config : TopicConfig, optional
        Topic names, types and frames; ``msg_config/topics.yaml`` when omitted.
    vehicles : sequence of VehicleOutputs, optional
        A fleet's vehicles, each with its own output topics (the soil map is shared):
        a step's rows then hold all vehicles' wheels and one vehicle row each.

    """

    def __init__(
        self,
        path: str | Path,
        params: TerrainParams,
        *,
        typestore: Typestore | None = None,
        topic_config: TopicConfig | None = None,
        vehicles: Sequence[VehicleOutputs] | None = None,
    ) -> None:
        self.path = _fresh_bag_path(Path(path))
        self.typestore = typestore or jazzy_typestore()
        self.types = message_types(self.typestore)
        cfg = topic_config or load_topic_config()
        self._topic_config = cfg
        self.wheel_names = params.wheel_names
        self.world_frame = cfg.world_frame
        self.wheel_frames = [cfg.wheel_frame_of(w) for w in self.wheel_names]
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns: dict[str, Any] = {}
        self._lanes = _lanes(params, cfg, vehicles)
        self.wrench_topics = [t for lane in self._lanes for t in lane.wrench_topics]
        self.topics = {
            spec.key: (spec.topic, spec.msg_type)
            for spec in (cfg.layout, cfg.wheel_snapshot, cfg.vehicle_totals, cfg.soil_map)
        }
        for lane in self._lanes:
            own = lane.cfg
            specs = [own.layout, own.wheel_snapshot, own.vehicle_totals]
            if lane is self._lanes[0]:
                specs.append(cfg.soil_map)
            for spec in specs:
                self._conns[spec.topic] = self._writer.add_connection(
                    spec.topic, spec.msg_type, typestore=self.typestore
                )
        for topic in self.wrench_topics:
            self._conns[topic] = self._writer.add_connection(
                topic, cfg.wheel_wrench.msg_type, typestore=self.typestore
            )
        self._msgtypes = {topic: conn.msgtype for topic, conn in self._conns.items()}

    def write_raw(self, topic: str, time_ns: int, data: bytes) -> None:
        """Write one serialized (CDR) message of an output topic at ``time_ns``."""
        self._writer.write(self._conns[topic], int(time_ns), data)

    def write_msg(self, topic: str, time_ns: int, msg: Any) -> None:
        """Serialize a typestore message and write it."""
        self.write_raw(topic, time_ns, self.typestore.serialize_cdr(msg, self._msgtypes[topic]))

    def write_layout(self, time_ns: int) -> None:
        """Write the layout description (YAML text) of the snapshot and totals topics."""
        for lane in self._lanes:
            text = layout_yaml(lane.wheel_names, lane.cfg)
            self.write_msg(lane.cfg.layout.topic, time_ns, self.types.String(data=text))

    def write_rows(
        self,
        time_ns: int,
        model_time_s: float,
        table: NDArray,
        vehicle_row: NDArray,
        *,
        wrench_wheels: Iterable[int],
    ) -> None:
        """
        :meth:`write_step` from a step's wheel table and vehicle row.

        For a fleet (``vehicles``): the table holds all vehicles' wheels, ``vehicle_row``
        one row and ``model_time_s`` one time per vehicle, and ``wrench_wheels`` index
        all vehicles' wheels; each vehicle's messages go out in turn.
        """
        stamp_s = time_ns * 1e-9
        times = np.atleast_1d(model_time_s)
        rows = np.atleast_2d(vehicle_row)
        due = sorted(wrench_wheels)
        for i, lane in enumerate(self._lanes):
            first = lane.wheels.start
            own = table[first:lane.wheels.stop]
            for k in due:
                if k in lane.wheels:
                    self.write_msg(
                        lane.wrench_topics[k - first],
                        time_ns,
                        wheel_wrench_msg(
                            self.types, own, k - first, stamp_s, lane.wheel_frames[k - first]
                        ),
                    )
            self.write_msg(
                lane.cfg.wheel_snapshot.topic,
                time_ns,
                wheel_snapshot_msg(self.types, float(times[i]), lane.wheel_names, own),
            )
            self.write_msg(
                lane.cfg.vehicle_totals.topic,
                time_ns,
                vehicle_totals_msg(self.types, float(times[i]), rows[i]),
            )

    def write_map(self, time_ns: int, msg: Any) -> None:
        """Write a soil-map PointCloud2, from :class:`~terrain_soil.bridge.soil_map.SoilMapJob`."""
        self.write_msg(self.topics['soil_map'][0], time_ns, msg)

    def close(self) -> None:
        """Finish the bag (index and metadata.yaml)."""
        self._writer.close()

    def abort(self) -> None:
        """Drop the bag after an error."""
        self._writer.abort()


class BackgroundBagWriter(_StepWriter):
    """
    An :class:`OutputBagWriter` in a child process.

    Serializing and writing the output messages (rosbags is pure Python) so runs
    on the other core while this one steps the model.

    Steps are sent to the child in batches of ``batch_steps`` rows of arrays;
    the child builds and writes exactly the messages :meth:`OutputBagWriter.write_rows`
    writes, in the same order, so the bag is byte-identical to a synchronous one.
    An error in the child comes back as a :class:`BagEvalError` at the next batch or
    at :meth:`close`.
    """

    def __init__(
        self,
        path: str | Path,
        params: TerrainParams,
        *,
        batch_steps: int = 16,
        vehicles: Sequence[VehicleOutputs] | None = None,
    ) -> None:
        self.path = _fresh_bag_path(Path(path))
        self.typestore = jazzy_typestore()
        self.types = message_types(self.typestore)
        cfg = load_topic_config()
        self._map_topic = cfg.soil_map.topic
        self.world_frame = cfg.world_frame
        lanes = _lanes(params, cfg, vehicles)
        n, n_vehicles = lanes[-1].wheels.stop, len(lanes)
        self._batch = batch_steps
        self._time_ns = np.zeros(batch_steps, dtype=np.int64)
        # Which wheels' wrenches go out at each step.
        self._wrench_mask = np.zeros((batch_steps, n), dtype=bool)
        # One model time and vehicle row per vehicle.
        self._model_time_s = np.zeros((batch_steps, n_vehicles))
        self._tables = np.zeros((batch_steps, n, len(WHEEL_FIELDS)))
        self._vehicle = np.zeros((batch_steps, n_vehicles, len(VEHICLE_FIELDS)))
        self._pending = 0
        # fork: the child starts at once with the imported modules and the typestore.
        ctx = multiprocessing.get_context('fork')
        self._conn, child_conn = ctx.Pipe()
        self._process = ctx.Process(
            target=_bag_writer_child,
            name='terrain-soil-bag-writer',
            args=(child_conn, self.path, params, self.typestore, vehicles),
            daemon=True,
        )
        self._process.start()
        child_conn.close()

    def _expect(self, word: str) -> None:
        """Wait for the child's reply; anything but ``word`` is its error."""
        try:
            reply = self._conn.recv()
        except (EOFError, OSError):
            reply = ('error', f'the writer process ended (exit code {self._process.exitcode})')
        if reply[0] != word:
            self._stop()
            raise BagEvalError(f'writing the output bag {self.path} failed: {reply[1]}')

    def _send(self, item: tuple[Any, ...]) -> None:
        try:
            self._conn.send(item)
        except (BrokenPipeError, OSError):
            # The child stopped on an error: its reason is waiting in the pipe.
            self._expect('closed')

    def _flush(self) -> None:
        k = self._pending
        if k:
            self._send(
                (
                    'steps',
                    self._time_ns[:k].copy(),
                    self._model_time_s[:k].copy(),
                    self._tables[:k].copy(),
                    self._vehicle[:k].copy(),
                    self._wrench_mask[:k].copy(),
                )
            )
            self._pending = 0

    def write_layout(self, time_ns: int) -> None:
        """See :meth:`OutputBagWriter.write_layout`."""
        self._send(('layout', int(time_ns)))

    def write_rows(
        self,
        time_ns: int,
        model_time_s: float,
        table: NDArray,
        vehicle_row: NDArray,
        *,
        wrench_wheels: Iterable[int],
    ) -> None:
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
        self._send(
            (
                'raw',
                self._map_topic,
                int(time_ns),
                bytes(self.typestore.serialize_cdr(msg, 'sensor_msgs/msg/PointCloud2')),
            )
        )

    def close(self) -> None:
        """Write what is pending, finish the bag and wait for the child."""
        self._flush()
        self._send(('close',))
        self._expect('closed')
        self._stop()

    def abort(self) -> None:
        """Drop the bag after an error (or an interrupt)."""
        try:
            self._conn.send(('abort',))
        except (BrokenPipeError, OSError):
            pass
        self._stop()

    def _stop(self) -> None:
        self._process.join(timeout=10.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
        self._conn.close()


def _bag_writer_child(
    conn: Any,
    path: Path,
    params: TerrainParams,
    typestore: Typestore,
    vehicles: Sequence[VehicleOutputs] | None = None,
) -> None:
    """Run the child of :class:`BackgroundBagWriter`: its commands until close or abort."""
    # An interrupt reaches the whole process group: the parent decides (abort).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        writer = OutputBagWriter(path, params, typestore=typestore, vehicles=vehicles)
    except Exception as err:  # noqa: BLE001 - reported to the parent in one line
        conn.send(('error', f'{type(err).__name__}: {err}'))
        return
    try:
        while True:
            item = conn.recv()
            kind = item[0]
            if kind == 'steps':
                for t_ns, model_t, table, vehicle, mask in zip(*item[1:]):
                    wheels = np.flatnonzero(mask).tolist()
                    writer.write_rows(int(t_ns), model_t, table, vehicle, wrench_wheels=wheels)
            elif kind == 'raw':
                writer.write_raw(item[1], item[2], item[3])
            elif kind == 'layout':
                writer.write_layout(item[1])
            elif kind == 'close':
                writer.close()
                conn.send(('closed',))
                return
            else:
                writer.abort()
                return
    except EOFError:
        writer.abort()
    except Exception as err:  # noqa: BLE001 - reported to the parent in one line
        writer.abort()
        try:
            conn.send(('error', f'{type(err).__name__}: {err}'))
        except OSError:
            pass


def write_input_bag(
    path: str | Path,
    samples: Iterable[Any],
    params: TerrainParams,
    *,
    storage: str = 'mcap',
    joint_topic: str = '/joint_states',
    odom_topic: str | None = '/odom',
    odom_pose: str = 'full',
    pose_topic: str = '',
    pose_origin_xy_m: tuple[float, float] = (0.0, 0.0),
    extra_joint_names: Sequence[str] = (),
    typestore: Typestore | None = None,
) -> Path:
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
    plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
    if storage not in plugins:
        raise BagEvalError(f'storage must be mcap or sqlite3, got {storage!r}')
    if odom_pose not in ('full', 'zero', 'frozen'):
        raise BagEvalError(f'odom_pose must be full, zero or frozen, got {odom_pose!r}')
    path = Path(path)
    ts = typestore or jazzy_typestore()
    T = ts.types
    joints = list(extra_joint_names) + list(params['vehicle.spin_joint_names'])
    n_extra = len(extra_joint_names)
    with Writer(path, version=9, storage_plugin=plugins[storage]) as writer:
        c_joint = writer.add_connection(joint_topic, JOINT_STATE_TYPE, typestore=ts)
        c_odom = (
            writer.add_connection(odom_topic, ODOMETRY_TYPE, typestore=ts) if odom_topic else None
        )
        c_pose = writer.add_connection(pose_topic, POSE_TYPE, typestore=ts) if pose_topic else None
        frozen: tuple[float, float, float] | None = None
        for s in samples:
            sec, nsec = s_to_stamp(s.time_s)
            t_ns = sec * 1_000_000_000 + nsec

            def header(frame: str) -> Any:
                return T['std_msgs/msg/Header'](
                    stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec), frame_id=frame
                )

            def pose_msg(x: float, y: float, yaw: float) -> Any:
                return T['geometry_msgs/msg/Pose'](
                    position=T['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
                    orientation=T['geometry_msgs/msg/Quaternion'](
                        x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw)
                    ),
                )

            steer_names, steer = steer_joints(s, params['vehicle.steer_joint_names'])
            js = T[JOINT_STATE_TYPE](
                header=header('base_link'),
                name=joints + steer_names,
                position=np.concatenate((np.zeros(n_extra), s.wheel_angle_rad, steer)),
                velocity=np.concatenate(
                    (np.zeros(n_extra), s.spin_rad_s, np.zeros(len(steer_names)))
                ),
                effort=np.zeros(0),
            )
            writer.write(c_joint, t_ns, ts.serialize_cdr(js, JOINT_STATE_TYPE))
            if c_pose is not None:
                ps = T[POSE_TYPE](
                    header=header('utm'),
                    pose=pose_msg(
                        s.x_m + pose_origin_xy_m[0], s.y_m + pose_origin_xy_m[1], s.yaw_rad
                    ),
                )
                writer.write(c_pose, t_ns, ts.serialize_cdr(ps, POSE_TYPE))
            if c_odom is not None:
                if odom_pose == 'zero':
                    pose = (0.0, 0.0, 0.0)
                elif odom_pose == 'frozen':
                    frozen = frozen or (s.x_m, s.y_m, s.yaw_rad)
                    pose = frozen
                else:
                    pose = (s.x_m, s.y_m, s.yaw_rad)
                vec = T['geometry_msgs/msg/Vector3']
                odom = T[ODOMETRY_TYPE](
                    header=header('odom'),
                    child_frame_id='base_link',
                    pose=T['geometry_msgs/msg/PoseWithCovariance'](
                        pose=pose_msg(*pose), covariance=np.zeros(36)
                    ),
                    twist=T['geometry_msgs/msg/TwistWithCovariance'](
                        twist=T['geometry_msgs/msg/Twist'](
                            linear=vec(x=s.vx_m_s, y=getattr(s, 'vy_m_s', 0.0), z=0.0),
                            angular=vec(x=0.0, y=0.0, z=s.yaw_rate_rad_s),
                        ),
                        covariance=np.zeros(36),
                    ),
                )
                writer.write(c_odom, t_ns, ts.serialize_cdr(odom, ODOMETRY_TYPE))
    return path
