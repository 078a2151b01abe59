"""
Topic names, message types, QoS and frames of the package.

They are read once from ``msg_config/topics.yaml``.

:class:`TopicConfig` is the one typed view of that file: the node, the bag
reader and writer, the demo vehicle and the tests take their names, types,
QoS and frames from it instead of walking the YAML. Imports nothing of the
model (nor numba), so that the loopback-environment helper and the launch file
can read it cheaply.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
import sys
from typing import Any

import yaml

__all__ = [
    'QosSpec',
    'TopicConfig',
    'TopicConfigError',
    'TopicSpec',
    'load_topic_config',
    'msg_config_dir',
]

_RELIABILITY = ('reliable', 'best_effort')
_HISTORY = ('keep_last', 'keep_all')
_DURABILITY = ('volatile', 'transient_local')
_INPUTS = ('joint_states', 'odometry', 'pose')
_OUTPUTS = (
    'wheel_wrench',
    'wheel_snapshot',
    'vehicle_totals',
    'layout',
    'diagnostics',
    'soil_map',
)

# Outputs of all vehicles of a fleet together; the rest are each vehicle's.
_SHARED = ('diagnostics', 'soil_map')
# The namespace of the outputs, inside which a fleet vehicle's own go.
_OWN_PREFIX = '/terrain_soil/'


class TopicConfigError(ValueError):
    """A topic config file that is missing a key or has a value out of its choices."""


@dataclass(frozen=True)
class QosSpec:
    """
    A QoS profile by its policy names (``msg_config/topics.yaml`` ``qos:`` entry).

    Attributes
    ----------
    reliability : str
        ``reliable`` or ``best_effort``.
    history : str
        ``keep_last`` or ``keep_all``.
    depth : int
        Queue depth [messages].
    durability : str
        ``volatile`` or ``transient_local`` (latched).

    """

    reliability: str
    history: str
    depth: int
    durability: str


@dataclass(frozen=True)
class TopicSpec:
    """
    One topic: its name (``{wheel}`` filled per wheel where it has one), type and QoS.

    Attributes
    ----------
    key : str
        Key in ``topics.yaml`` (``joint_states``, ``wheel_wrench``, ...).
    topic : str
        Topic name; '' disables an optional input.
    msg_type : str
        Message type, e.g. ``sensor_msgs/msg/JointState``.
    qos : QosSpec
        QoS of the publishers and subscriptions.

    """

    key: str
    topic: str
    msg_type: str
    qos: QosSpec

    def name(self, **fields: str) -> str:
        """Return the topic name with ``{wheel}`` (and any other field) filled in."""
        return self.topic.format(**fields)


@dataclass(frozen=True)
class TopicConfig:
    """
    Inputs, outputs and frames of terrain_soil (``msg_config/topics.yaml``).

    Attributes
    ----------
    joint_states, odometry, pose : TopicSpec
        Inputs; ``pose.topic`` '' when the separate pose input is off.
    wheel_wrench, wheel_snapshot, vehicle_totals, layout, diagnostics, soil_map : TopicSpec
        Outputs; ``wheel_wrench.topic`` has a ``{wheel}`` field.
    world_frame : str
        Frame of poses and the soil map.
    wheel_frame : str
        Frame of a wheel's wrench, with a ``{wheel}`` field.

    """

    joint_states: TopicSpec
    odometry: TopicSpec
    pose: TopicSpec
    wheel_wrench: TopicSpec
    wheel_snapshot: TopicSpec
    vehicle_totals: TopicSpec
    layout: TopicSpec
    diagnostics: TopicSpec
    soil_map: TopicSpec
    world_frame: str
    wheel_frame: str

    @classmethod
    def from_mapping(cls, tree: Any, *, source: str = 'topic config') -> TopicConfig:
        """
        Build and check the config from the parsed YAML of ``topics.yaml``.

        Raises
        ------
        TopicConfigError
            One line naming the missing key or the bad value, and ``source``.

        """

        def need(mapping: Any, key: str, where: str) -> Any:
            if not isinstance(mapping, dict) or key not in mapping:
                raise TopicConfigError(f'{source}: {where}{key} is missing')
            return mapping[key]

        qos_tree = need(tree, 'qos', '')
        qos: dict[str, QosSpec] = {}
        for name, entry in (qos_tree or {}).items():
            values = {
                k: need(entry, k, f'qos.{name}.')
                for k in ('reliability', 'history', 'depth', 'durability')
            }
            for key, choices in (
                ('reliability', _RELIABILITY),
                ('history', _HISTORY),
                ('durability', _DURABILITY),
            ):
                if values[key] not in choices:
                    raise TopicConfigError(
                        f'{source}: qos.{name}.{key} is {values[key]!r}, '
                        f'expected one of {", ".join(choices)}'
                    )
            if not isinstance(values['depth'], int) or values['depth'] < 1:
                raise TopicConfigError(f'{source}: qos.{name}.depth must be a positive integer')
            qos[name] = QosSpec(**values)

        def topic(section: str, key: str) -> TopicSpec:
            entry = need(need(tree, section, ''), key, f'{section}.')
            profile = need(entry, 'qos', f'{section}.{key}.')
            if profile not in qos:
                raise TopicConfigError(
                    f'{source}: {section}.{key}.qos names {profile!r}, which is '
                    f'not under qos: ({", ".join(qos)})'
                )
            return TopicSpec(
                key,
                str(need(entry, 'topic', f'{section}.{key}.') or ''),
                str(need(entry, 'type', f'{section}.{key}.')),
                qos[profile],
            )

        frames = need(tree, 'frames', '')
        topics = {key: topic('inputs', key) for key in _INPUTS}
        topics.update({key: topic('outputs', key) for key in _OUTPUTS})
        return cls(
            **topics,
            world_frame=str(need(frames, 'world', 'frames.')),
            wheel_frame=str(need(frames, 'wheel', 'frames.')),
        )

    @property
    def inputs(self) -> tuple[TopicSpec, ...]:
        """Return the input topics (the pose one even when it is off)."""
        return tuple(getattr(self, key) for key in _INPUTS)

    @property
    def outputs(self) -> tuple[TopicSpec, ...]:
        """Return the output topics."""
        return tuple(getattr(self, key) for key in _OUTPUTS)

    def wheel_frame_of(self, wheel: str) -> str:
        """Return the frame of one wheel's wrench."""
        return self.wheel_frame.format(wheel=wheel)

    def for_vehicle(self, name: str) -> TopicConfig:
        """
        Return the topics of one named vehicle of a fleet (``vehicles.names``).

        Its inputs are in the namespace ``/<name>`` (``/lead/joint_states``), its
        outputs under ``/terrain_soil/<name>/`` (``/terrain_soil/lead/vehicle``), its
        wheel frames ``<name>/<wheel>``. The diagnostics and the soil map stay shared:
        one array with a status per vehicle, one soil. '' returns this config.
        """
        if not name:
            return self

        def inside(spec: TopicSpec) -> TopicSpec:
            topic = spec.topic
            if not topic:
                return spec
            if topic.startswith(_OWN_PREFIX):
                topic = f'{_OWN_PREFIX}{name}/{topic[len(_OWN_PREFIX):]}'
            else:
                topic = f'/{name}/{topic.lstrip("/")}'
            return dataclasses.replace(spec, topic=topic)

        own = {key: inside(getattr(self, key)) for key in _INPUTS + _OUTPUTS if key not in _SHARED}
        return dataclasses.replace(self, **own, wheel_frame=f'{name}/{self.wheel_frame}')

    def with_pose_topic(self, topic: str) -> TopicConfig:
        """Return a copy with the separate PoseStamped input on ``topic`` ('' turns it off)."""
        return dataclasses.replace(self, pose=dataclasses.replace(self.pose, topic=topic))


def msg_config_dir() -> Path:
    """
    Find the ``msg_config`` folder: of the source tree, or of the install's share.

    colcon and pip put the package at ``<prefix>/lib/pythonX.Y/site-packages/terrain_soil``
    and its data at ``<prefix>/share/terrain_soil``; found from this file, so that no
    ROS tool (ament_index_python) is needed.
    """
    package_dir = Path(__file__).resolve().parents[1]
    candidates = [
        package_dir.parent / 'msg_config',
        Path(sys.prefix) / 'share' / 'terrain_soil' / 'msg_config',
    ]
    if len(package_dir.parents) > 3:
        candidates.insert(1, package_dir.parents[3] / 'share' / 'terrain_soil' / 'msg_config')
    for c in candidates:
        if (c / 'topics.yaml').is_file():
            return c
    raise FileNotFoundError(
        'msg_config/topics.yaml not found next to terrain_soil or in its share'
    )


def load_topic_config(path: str | Path | None = None) -> TopicConfig:
    """
    Read ``msg_config/topics.yaml`` (or ``path``) into a :class:`TopicConfig`.

    Raises
    ------
    TopicConfigError
        For a file that cannot be read or lacks a key (one line).

    """
    path = Path(path) if path else msg_config_dir() / 'topics.yaml'
    try:
        tree = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise TopicConfigError(f'cannot read the topic config {path}: {err}') from err
    return TopicConfig.from_mapping(tree, source=str(path))
