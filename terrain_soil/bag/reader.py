"""
Reading rosbag2 bags (MCAP or sqlite3) with rosbags: metadata, checks, topic choice, messages.

A bag that cannot be read is refused with a :class:`~terrain_soil.bag.errors.BagEvalError`
whose one-line message says what the bag does contain.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys.store import Typestore
from terrain_soil.bag.errors import BagEvalError, BagMetadataError
from terrain_soil.bag.typestore import jazzy_typestore
from terrain_soil.bridge.messages import stamp_to_s
from terrain_soil.bridge.topics import load_topic_config, TopicConfig
from terrain_soil.bridge.vehicle_description import (
    ROBOT_DESCRIPTION_TOPIC,
    ROBOT_DESCRIPTION_TYPE,
)
import yaml

__all__ = [
    'JOINT_STATE_TYPE',
    'ODOMETRY_TYPE',
    'POSE_TYPE',
    'PREFIX_JOINT_MESSAGES',
    'PREFIX_MAX_MESSAGES',
    'BagInputs',
    'BagMetadata',
    'InputMessage',
    'TopicSelection',
    'bag_topics',
    'input_kinds',
    'iter_messages',
    'open_inputs',
    'read_bag_metadata',
    'read_output_bag',
    'read_robot_description',
    'select_topics',
]

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
POSE_TYPE = 'geometry_msgs/msg/PoseStamped'
# Header stamps this far from the receive times are in another time base (sim vs wall).
_STAMP_OFFSET_LIMIT_S = 1.0


# --- metadata.yaml ------------------------------------------------------------------------
@dataclass(frozen=True)
class BagMetadata:
    """
    What a bag's ``metadata.yaml`` says.

    Attributes
    ----------
    storage : str
        ``storage_identifier`` (``mcap``, ``sqlite3``), '' when absent.
    message_count : int
        Messages of all topics.
    topics : tuple of (str, str)
        ``(topic, message type)`` per listed topic, in file order; the name is '?' and the
        type '' where the file leaves them out.

    """

    storage: str
    message_count: int
    topics: tuple[tuple[str, str], ...]


def read_bag_metadata(path: str | Path) -> BagMetadata:
    """
    Parse the ``metadata.yaml`` of a bag folder (the one parser of it in terrain_soil).

    Parameters
    ----------
    path : str or Path
        The bag folder.

    Returns
    -------
    BagMetadata

    Raises
    ------
    BagMetadataError
        When the file is missing, is not YAML or has no ``rosbag2_bagfile_information``.

    """
    file = Path(path) / 'metadata.yaml'
    try:
        info = yaml.safe_load(file.read_text())['rosbag2_bagfile_information']
        listed = info.get('topics_with_message_count') or []
        entries = [t.get('topic_metadata') or {} for t in listed]
        return BagMetadata(
            storage=str(info.get('storage_identifier') or ''),
            message_count=int(info.get('message_count') or 0),
            topics=tuple((str(e.get('name', '?')), str(e.get('type') or '')) for e in entries),
        )
    except Exception as err:  # noqa: BLE001 - any malformed file becomes one line
        detail = ' '.join(str(err).split()) or type(err).__name__
        raise BagMetadataError(f'{file} cannot be read ({detail})') from err


def _metadata_topics(meta: BagMetadata | None) -> str:
    """Return the topics a metadata.yaml names, for a refusal line."""
    if meta is None:
        return 'an unreadable metadata.yaml'
    listed = [f'{name} ({msgtype or "type missing"})' for name, msgtype in meta.topics]
    return ', '.join(listed) or 'no topics'


def _metadata_or_none(path: Path) -> BagMetadata | None:
    try:
        return read_bag_metadata(path)
    except BagMetadataError:
        return None


def _check_metadata_types(path: Path) -> None:
    """Refuse a metadata.yaml that names topics without their message types."""
    meta = _metadata_or_none(path)
    # Other metadata problems are reported by the reader.
    if meta is None:
        return
    untyped = [name for name, msgtype in meta.topics if not msgtype]
    if untyped:
        raise BagEvalError(
            f'{path}/metadata.yaml gives no message type for {", ".join(untyped)}; '
            f'it names {_metadata_topics(meta)}; `ros2 bag reindex {path}` rebuilds '
            'it from the storage file'
        )


# --- topics ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class TopicSelection:
    """
    The input topics chosen in a bag.

    Attributes
    ----------
    joint_topic, odom_topic : str
        JointState and Odometry topics; the JointState one is '' for none (only with
        ``assume_rolling``).
    pose_topic : str
        PoseStamped topic, '' for none.
    notes : tuple of str
        One line per choice that was not the configured one.

    """

    joint_topic: str
    odom_topic: str
    pose_topic: str = ''
    notes: tuple[str, ...] = ()


#: ``choose`` of :func:`open_inputs`: the bag's topics -> (selection, {topic: (kind, vehicle)}).
Chooser = Callable[[dict[str, tuple[str, int]]], tuple[TopicSelection, dict[str, tuple[str, str]]]]


def _describe_topics(topics: dict[str, tuple[str, int]]) -> str:
    if not topics:
        return 'no topics'
    return ', '.join(
        f'{name} ({msgtype}, {count} msgs)' for name, (msgtype, count) in sorted(topics.items())
    )


def select_topics(
    topics: dict[str, tuple[str, int]],
    *,
    joint_topic: str | None = None,
    odom_topic: str | None = None,
    pose_topic: str | None = None,
    topic_config: TopicConfig | None = None,
    assume_rolling: bool = False,
) -> TopicSelection:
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
    topic_config : TopicConfig, optional
        The configured topics; read from msg_config when omitted.
    assume_rolling : bool, default False
        Joint states are optional (the wheel spin is derived from the odometry twist):
        without a JointState topic the selection's ``joint_topic`` is ''.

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
    notes: list[str] = []

    def pick(kind: str, flag: str, requested: str | None, configured: str, msgtype: str) -> str:
        if requested:
            if requested not in topics:
                raise BagEvalError(
                    f'{flag} {requested} is not in the bag; it holds {_describe_topics(topics)}'
                )
            if topics[requested][0] != msgtype:
                raise BagEvalError(
                    f'{requested} is {topics[requested][0]}, not {msgtype}; '
                    f'pass {flag} with a {msgtype} topic'
                )
            return requested
        if configured in topics and topics[configured][0] == msgtype:
            return configured
        candidates = sorted(name for name, (t, _) in topics.items() if t == msgtype)
        if len(candidates) == 1:
            notes.append(
                f'{kind}: using {candidates[0]} ({msgtype}); {configured} is not in the bag'
            )
            return candidates[0]
        if not candidates and msgtype == JOINT_STATE_TYPE:
            if assume_rolling:
                return ''
            if any(t == ODOMETRY_TYPE for t, _ in topics.values()):
                raise BagEvalError(
                    f'no {msgtype} topic ({kind}) in the bag; it holds '
                    f'{_describe_topics(topics)}; pass --assume-rolling to derive the wheel '
                    'spin from the odometry twist (rolling without slip: shear not measured)'
                )
        if not candidates:
            raise BagEvalError(
                f'no {msgtype} topic ({kind}) in the bag; it holds '
                f'{_describe_topics(topics)}; pass {flag} TOPIC to name one'
            )
        raise BagEvalError(
            f'several {msgtype} topics in the bag ({", ".join(candidates)}); '
            f'pass {flag} to choose one'
        )

    joint = pick(
        'joint states', '--joint-topic', joint_topic, cfg.joint_states.topic, JOINT_STATE_TYPE
    )
    odom = pick('odometry', '--odom-topic', odom_topic, cfg.odometry.topic, ODOMETRY_TYPE)
    pose = ''
    configured_pose = cfg.pose.topic
    if pose_topic or configured_pose:
        pose = pick('pose', '--pose-topic', pose_topic, configured_pose, POSE_TYPE)
    else:
        spare = sorted(name for name, (t, _) in topics.items() if t == POSE_TYPE)
        if spare:
            notes.append(
                f'pose: {", ".join(spare)} ({POSE_TYPE}) not used; pass --pose-topic to use it'
            )
    return TopicSelection(joint, odom, pose, tuple(notes))


# --- input messages --------------------------------------------------------------------------
#: Joint-state messages read ahead for the checks that look at the whole bag (joint names,
#: stamp base); the messages before them of the other input topics are read ahead too.
PREFIX_JOINT_MESSAGES = 200
#: At most this many input messages are read ahead, whatever the topics' rates.
PREFIX_MAX_MESSAGES = 20_000


@dataclass(frozen=True)
class InputMessage:
    """One input message: receive time, kind ('joint', 'odom', 'pose'), stamp, message, vehicle."""

    log_time_ns: int
    kind: str
    stamp_s: float
    msg: Any
    vehicle: str = ''


@dataclass
class BagInputs:
    """
    The input messages of an open bag, streamed in receive order, and what is known about it.

    Made by :func:`open_inputs`; close it (or use it as a context manager) when done.
    :meth:`messages` yields the messages once, decoding them as they are read, so that
    memory does not grow with the bag's length.

    Attributes
    ----------
    prefix : list of InputMessage
        The messages read ahead for the checks (see :func:`open_inputs`), in receive order;
        emptied as :meth:`messages` yields them.
    selection : TopicSelection
        The input topics.
    topics : dict
        ``topic -> (message type, message count)`` of the bag.
    storage : str
        Storage identifier.
    start_ns : int
        Receive time of the first input message [ns].
    end_ns : int
        Receive time of the newest input message read so far; the last one's once
        :meth:`messages` is exhausted [ns].
    estimated_end_ns : int
        The bag's end time from its index (all topics), for a progress total [ns].
    notes : list of str
        One line per choice or correction made.
    stamps_from_receive_time : bool
        True when the header stamps are in another time base and receive times are used.
    exhausted : bool
        True once every input message has been read.

    """

    prefix: list[InputMessage]
    selection: TopicSelection
    topics: dict[str, tuple[str, int]]
    storage: str
    start_ns: int
    end_ns: int
    estimated_end_ns: int
    notes: list[str] = field(default_factory=list)
    stamps_from_receive_time: bool = False
    exhausted: bool = False
    _rest: Iterator[InputMessage] | None = field(default=None, repr=False)
    _reader: AnyReader | None = field(default=None, repr=False)

    def messages(self) -> Iterator[InputMessage]:
        """
        Yield every input message once, the read-ahead ones first, in receive order.

        Raises
        ------
        BagEvalError
            When the bag turns out truncated or corrupt part-way (one line).

        """
        prefix = deque(self.prefix)
        self.prefix.clear()
        while prefix:
            yield prefix.popleft()
        if self._rest is None:
            return
        for item in self._rest:
            if self.stamps_from_receive_time:
                item = replace(item, stamp_s=item.log_time_ns * 1e-9)
            self.end_ns = item.log_time_ns
            yield item
        self.exhausted = True

    def close(self) -> None:
        """Close the bag's reader."""
        self._rest = None
        if self._reader is not None:
            self._reader.close()
            self._reader = None

    def __enter__(self) -> BagInputs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- reading ---------------------------------------------------------------------------------
def _check_bag_path(path: Path) -> None:
    if not path.exists():
        raise BagEvalError(f'{path} does not exist')
    if path.is_file():
        if path.suffix in ('.mcap', '.db3') and (path.parent / 'metadata.yaml').is_file():
            raise BagEvalError(f'{path} is a file of a rosbag2; pass its folder {path.parent}')
        raise BagEvalError(
            f'{path} is a file, not a rosbag2 folder (a folder with metadata.yaml '
            'and .mcap or .db3 files)'
        )
    if not (path / 'metadata.yaml').is_file():
        storage = sorted(p.name for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
        if storage:
            raise BagEvalError(
                f'{path} has {", ".join(storage)} but no metadata.yaml; '
                f'recreate it with `ros2 bag reindex {path}`'
            )
        raise BagEvalError(
            f'{path} is not a rosbag2 folder: no metadata.yaml and no .mcap or .db3 files'
        )


def _topic_counts(reader: AnyReader) -> dict[str, tuple[str, int]]:
    """``topic -> (message type, message count)`` over the connections of an open reader."""
    topics: dict[str, tuple[str, int]] = {}
    for conn in reader.connections:
        old = topics.get(conn.topic, (conn.msgtype, 0))
        topics[conn.topic] = (conn.msgtype, old[1] + conn.msgcount)
    return topics


def _deserializer(reader: AnyReader, fallback: Typestore) -> Callable[[bytes, str, str], Any]:
    """Decode with the bag's own definitions, else with the standard Jazzy ones."""

    def decode(raw: bytes, msgtype: str, topic: str) -> Any:
        if msgtype in reader.typestore.types:
            return reader.typestore.deserialize_cdr(raw, msgtype)
        if msgtype in fallback.types:
            return fallback.deserialize_cdr(raw, msgtype)
        raise BagEvalError(
            f'cannot decode {topic}: the bag has no definition of {msgtype} and it '
            'is not a standard ROS 2 Jazzy message'
        )

    return decode


def open_inputs(
    path: str | Path,
    *,
    joint_topic: str | None = None,
    odom_topic: str | None = None,
    pose_topic: str | None = None,
    assume_rolling: bool = False,
    choose: Chooser | None = None,
) -> BagInputs:
    """
    Open the input messages of a rosbag2 bag (MCAP or sqlite3) for one streaming pass.

    The bag is checked first: its topics (see :func:`select_topics`) and its first
    messages. The checks that concern the whole bag are decided on a bounded prefix
    read ahead here: the first :data:`PREFIX_JOINT_MESSAGES` joint-state messages and
    the other input messages received before them, at most
    :data:`PREFIX_MAX_MESSAGES` in all. The header-stamp base (header stamps in
    another clock than the receive times, which are then used as stamps) is decided
    on the first 200 of them; the caller checks the joint names on them
    (``BagInputs.prefix``). The rest is decoded only as :meth:`BagInputs.messages`
    yields it, so that memory does not grow with the bag's length.

    Parameters
    ----------
    path : str or Path
        The bag folder.
    joint_topic, odom_topic, pose_topic : str, optional
        Topics named on the command line (see :func:`select_topics`).
    assume_rolling : bool, default False
        Joint states are optional (see :func:`select_topics`).
    choose : callable, optional
        ``choose(topics) -> (selection, {topic: (kind, vehicle)})`` in place of
        :func:`select_topics`: the topics of several vehicles (:mod:`.fleet_inputs`).

    Returns
    -------
    BagInputs
        Open: close it when done.

    Raises
    ------
    BagEvalError
        For a path that is not a bag, an empty, truncated or undecodable bag, or one
        without the needed topics; one line that says what the bag contains. A bag
        found truncated after the prefix raises it from :meth:`BagInputs.messages`.

    """
    path = Path(path)
    _check_bag_path(path)
    _check_metadata_types(path)
    fallback = jazzy_typestore()
    try:
        reader = AnyReader([path], default_typestore=fallback)
        reader.open()
    except Exception as err:  # noqa: BLE001 - any failure of a foreign file becomes one line
        detail = ' '.join(str(err).split()) or type(err).__name__
        raise BagEvalError(
            f'{path} cannot be opened as a rosbag2, it is truncated or corrupt '
            f'({detail}); its metadata names {_metadata_topics(_metadata_or_none(path))}'
        ) from err
    try:
        flags = {'joint_topic': joint_topic, 'odom_topic': odom_topic, 'pose_topic': pose_topic}
        choose = choose or partial(_chosen, **flags, assume_rolling=assume_rolling)
        return _open_inputs(reader, path, fallback, choose)
    except BaseException:
        reader.close()
        raise


def _decoded(
    reader: AnyReader,
    path: Path,
    fallback: Typestore,
    kinds: dict[str, tuple[str, str]],
    topics: dict[str, tuple[str, int]],
) -> Iterator[InputMessage]:
    """Decode the input messages one by one; a corrupt file becomes one BagEvalError line."""
    decode = _deserializer(reader, fallback)
    connections = [c for c in reader.connections if c.topic in kinds]
    count = 0
    try:
        for conn, log_ns, raw in reader.messages(connections=connections):
            msg = decode(raw, conn.msgtype, conn.topic)
            count += 1
            kind, vehicle = kinds[conn.topic]
            yield InputMessage(int(log_ns), kind, stamp_to_s(msg.header.stamp), msg, vehicle)
    except BagEvalError:
        raise
    except Exception as err:  # noqa: BLE001 - a truncated or corrupt file becomes one line
        detail = ' '.join(str(err).split()) or type(err).__name__
        raise BagEvalError(
            f'{path} is truncated or corrupt after {count} input messages '
            f'({detail}); it holds {_describe_topics(topics)}'
        ) from err


def input_kinds(selection: TopicSelection, vehicle: str = '') -> dict[str, tuple[str, str]]:
    """Return ``topic -> (kind, vehicle)`` of a selection's topics: odometry, joints, pose."""
    pairs = (
        ('odom', selection.odom_topic),
        ('joint', selection.joint_topic),
        ('pose', selection.pose_topic),
    )
    return {topic: (kind, vehicle) for kind, topic in pairs if topic}


def _chosen(
    topics: dict[str, tuple[str, int]], **flags: Any
) -> tuple[TopicSelection, dict[str, tuple[str, str]]]:
    selection = select_topics(topics, **flags)
    return selection, input_kinds(selection)


def _open_inputs(reader: AnyReader, path: Path, fallback: Typestore, choose: Chooser) -> BagInputs:
    topics = _topic_counts(reader)
    storage = _storage_of(path)
    if not topics:
        raise BagEvalError(f'{path} is an empty bag ({storage}): it has no topics')
    if sum(count for _, count in topics.values()) == 0:
        raise BagEvalError(f'{path} is an empty bag ({storage}): {_describe_topics(topics)}')
    selection, kinds = choose(topics)
    for topic in kinds:
        if topics[topic][1] == 0:
            raise BagEvalError(
                f'{topic} has no messages; the bag holds {_describe_topics(topics)}'
            )
    stream = _decoded(reader, path, fallback, kinds, topics)
    prefix: list[InputMessage] = []
    joints = 0
    exhausted = True
    for item in stream:
        prefix.append(item)
        joints += item.kind == 'joint'
        if joints >= PREFIX_JOINT_MESSAGES or len(prefix) >= PREFIX_MAX_MESSAGES:
            exhausted = False
            break
    if not prefix:
        raise BagEvalError(
            f'{path} has no readable input messages; it holds {_describe_topics(topics)}'
        )
    try:
        estimated_end_ns = max(int(reader.end_time), prefix[-1].log_time_ns)
    except Exception:  # noqa: BLE001 - an index without times only costs the progress total
        estimated_end_ns = prefix[-1].log_time_ns
    inputs = BagInputs(
        prefix,
        selection,
        topics,
        storage,
        prefix[0].log_time_ns,
        prefix[-1].log_time_ns,
        estimated_end_ns,
        notes=list(selection.notes),
        exhausted=exhausted,
        _rest=None if exhausted else stream,
        _reader=reader,
    )
    _check_stamp_base(inputs)
    return inputs


def _storage_of(path: Path) -> str:
    meta = _metadata_or_none(path)
    return (meta.storage if meta is not None else '') or 'unknown storage'


def _check_stamp_base(inputs: BagInputs) -> None:
    """Use receive times as stamps where the header stamps are in another time base."""
    offsets = np.array([m.log_time_ns * 1e-9 - m.stamp_s for m in inputs.prefix[:200]])
    offset = float(np.median(offsets))
    if abs(offset) > _STAMP_OFFSET_LIMIT_S:
        inputs.stamps_from_receive_time = True
        inputs.notes.append(
            f"header stamps are {offset:.3f} s {'behind' if offset > 0 else 'ahead of'} the bag's "
            'receive times (another clock); stamps taken from the receive times'
        )
        inputs.prefix[:] = [replace(m, stamp_s=m.log_time_ns * 1e-9) for m in inputs.prefix]


def iter_messages(
    path: str | Path, topics: Sequence[str] | None = None
) -> Iterator[tuple[str, str, int, bytes]]:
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
            return _topic_counts(reader)
    except Exception as err:  # noqa: BLE001 - any failure of a foreign file becomes one line
        raise BagEvalError(f'{path} cannot be opened as a rosbag2 ({err})') from err


def read_robot_description(
    path: str | Path, *, topic: str = ROBOT_DESCRIPTION_TOPIC
) -> tuple[str, int] | None:
    """
    Read the URDF a bag recorded on ``/robot_description`` (``std_msgs/msg/String``).

    Parameters
    ----------
    path : str or Path
        The bag folder (checked as :func:`open_inputs` does).
    topic : str, default "/robot_description"
        The topic.

    Returns
    -------
    (str, int) or None
        The first message's text and the number of messages on the topic; None when the
        bag has no such topic or no message on it.

    Raises
    ------
    BagEvalError
        When the message cannot be read (one line). A bag that does not open gives None:
        :func:`open_inputs` then says what is wrong with it.

    """
    path = Path(path)
    _check_bag_path(path)
    try:
        reader = AnyReader([path], default_typestore=jazzy_typestore())
        reader.open()
    except Exception:  # noqa: BLE001 - a bag that does not open: open_inputs says why
        return None
    try:
        conns = [
            c for c in reader.connections
            if c.topic == topic and c.msgtype == ROBOT_DESCRIPTION_TYPE
        ]
        count = sum(c.msgcount for c in conns)
        # No connections would mean every connection to rosbags.
        for conn, _, raw in reader.messages(connections=conns) if conns else ():
            return str(reader.deserialize(raw, conn.msgtype).data), count
    except Exception as err:  # noqa: BLE001 - any failure of a foreign file becomes one line
        detail = ' '.join(str(err).split()) or type(err).__name__
        raise BagEvalError(f'{path}: {topic} cannot be read ({detail})') from err
    finally:
        reader.close()
    return None


def read_output_bag(path: str | Path) -> dict[str, list[tuple[int, Any]]]:
    """Read an output bag's messages by topic, deserialized: ``topic -> [(log_time_ns, msg)]``."""
    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)], default_typestore=jazzy_typestore()) as reader:
        for conn, log_ns, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (int(log_ns), reader.deserialize(raw, conn.msgtype))
            )
    return out
