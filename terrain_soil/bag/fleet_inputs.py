"""
The vehicles of a fleet in a bag: their parameters, input topics and checks (``vehicles.names``).

With ``vehicles.names`` in the parameters (:mod:`terrain_soil.core.fleet_params`) the
evaluator reads each vehicle's inputs from the topics the node subscribes to,
``/<name>/joint_states`` and ``/<name>/odom``
(:meth:`~terrain_soil.bridge.topics.TopicConfig.for_vehicle`): :class:`FleetTopics`
chooses them in a bag for :func:`~terrain_soil.bag.reader.open_inputs`, which then
tags every message with its vehicle. The flags that name one vehicle's topics
(``--joint-topic``, ``--odom-topic``, ``--pose-topic``) and its URDF (``--urdf``, a
recorded ``/robot_description``) do not apply to a fleet: each vehicle's params file
(``vehicles.params_files``) gives its ``vehicle.urdf_file``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from terrain_soil.bag.errors import BagEvalError
from terrain_soil.bag.reader import (
    _describe_topics,
    BagInputs,
    input_kinds,
    JOINT_STATE_TYPE,
    ODOMETRY_TYPE,
    POSE_TYPE,
    TopicSelection,
)
from terrain_soil.bridge.topics import load_topic_config, TopicConfig
from terrain_soil.core.fleet_params import fleet_names, fleet_vehicles
from terrain_soil.core.params import TerrainParams

__all__ = ['FleetTopics', 'FleetVehicle', 'check_fleet_joints', 'fleet_in_bag']


@dataclass(frozen=True)
class FleetVehicle:
    """
    One vehicle of a fleet as the evaluator reads it.

    Attributes
    ----------
    name : str
        Its name (``vehicles.names``).
    topics : TopicConfig
        Its topics: inputs ``/<name>/...``, outputs ``/terrain_soil/<name>/...``.
    params : TerrainParams
        The fleet's parameters with its ``vehicle.*`` values (its wheels, joints).

    """

    name: str
    topics: TopicConfig
    params: TerrainParams


def fleet_in_bag(
    params: TerrainParams,
    *,
    joint_topic: str | None = None,
    odom_topic: str | None = None,
    pose_topic: str | None = None,
    topic_config: TopicConfig | None = None,
) -> list[FleetVehicle] | None:
    """
    Return the vehicles of ``vehicles.names``, or None for the one unnamed vehicle.

    Parameters
    ----------
    params : TerrainParams
        The evaluator's parameters.
    joint_topic, odom_topic, pose_topic : str, optional
        The one-vehicle topic flags: refused with a fleet.
    topic_config : TopicConfig, optional
        The configured topics; read from msg_config when omitted.

    Returns
    -------
    list of FleetVehicle or None

    Raises
    ------
    BagEvalError
        For a topic flag with a fleet (one line).
    ParamError
        For ``vehicles.*`` values that name no valid fleet.

    """
    names = fleet_names(params)
    if names is None:
        return None
    flags = [
        flag
        for flag, value in (
            ('--joint-topic', joint_topic),
            ('--odom-topic', odom_topic),
            ('--pose-topic', pose_topic),
        )
        if value
    ]
    if flags:
        raise BagEvalError(
            f'{" and ".join(flags)} name the topics of one vehicle, but vehicles.names gives '
            f'{len(names)} ({", ".join(names)}), read from /<name>/joint_states and '
            f'/<name>/odom; drop {" and ".join(flags)}'
        )
    cfg = topic_config or load_topic_config()
    return [
        FleetVehicle(name, cfg.for_vehicle(name), params.replace(vehicle))
        for name, vehicle in (fleet_vehicles(params) or {}).items()
    ]


class FleetTopics:
    """
    Choose each vehicle's input topics in a bag: the ``choose`` of ``open_inputs``.

    Every vehicle's JointState and Odometry topic (and its PoseStamped one, when
    ``msg_config/topics.yaml`` configures a pose) must be in the bag with its type;
    with ``assume_rolling`` the JointState topic may be missing. No other topic of the
    type is taken in place of a missing one: with several vehicles it would be a guess.

    Parameters
    ----------
    vehicles : sequence of FleetVehicle
        The fleet.
    assume_rolling : bool, default False
        Joint states are optional.

    Attributes
    ----------
    selections : dict of str to TopicSelection
        Each vehicle's topics, once called.

    """

    def __init__(self, vehicles: Sequence[FleetVehicle], *, assume_rolling: bool = False) -> None:
        self.vehicles = list(vehicles)
        self.assume_rolling = assume_rolling
        self.selections: dict[str, TopicSelection] = {}

    def __call__(
        self, topics: dict[str, tuple[str, int]]
    ) -> tuple[TopicSelection, dict[str, tuple[str, str]]]:
        """
        Return the first vehicle's selection and ``topic -> (kind, vehicle)`` of all.

        Raises
        ------
        BagEvalError
            For a vehicle whose topic is missing or of another type: one line that
            lists the bag's topics.

        """
        kinds: dict[str, tuple[str, str]] = {}
        for vehicle in self.vehicles:
            selection = self._select(vehicle, topics)
            self.selections[vehicle.name] = selection
            kinds.update(input_kinds(selection, vehicle.name))
        return self.selections[self.vehicles[0].name], kinds

    def _select(self, vehicle: FleetVehicle, topics: dict[str, tuple[str, int]]) -> TopicSelection:
        cfg = vehicle.topics

        def need(topic: str, msgtype: str, kind: str, optional: bool = False) -> str:
            if topic in topics and topics[topic][0] == msgtype:
                return topic
            if topic in topics:
                raise BagEvalError(
                    f'vehicle {vehicle.name}: {topic} is {topics[topic][0]}, not {msgtype}; '
                    f'record its {kind} there as {msgtype}'
                )
            if optional:
                return ''
            rolling = (
                '; or pass --assume-rolling to derive the wheel spin from the odometry twist'
                if msgtype == JOINT_STATE_TYPE
                else ''
            )
            raise BagEvalError(
                f'vehicle {vehicle.name} (vehicles.names): {topic} ({kind}, {msgtype}) is not '
                f'in the bag; it holds {_describe_topics(topics)}; record the inputs of '
                f'each vehicle under /<name>/, or name only the vehicles the bag has{rolling}'
            )

        joint = need(
            cfg.joint_states.topic, JOINT_STATE_TYPE, 'joint states', self.assume_rolling
        )
        odom = need(cfg.odometry.topic, ODOMETRY_TYPE, 'odometry')
        pose = need(cfg.pose.topic, POSE_TYPE, 'pose') if cfg.pose.topic else ''
        return TopicSelection(joint, odom, pose)


def check_fleet_joints(inputs: BagInputs, vehicles: Sequence[FleetVehicle]) -> None:
    """
    Refuse a bag where a vehicle's JointState names none of its wheel spin joints.

    Decided, as for one vehicle, on the joint-state messages read ahead
    (``inputs.prefix``); a vehicle with none among them is not judged here.

    Raises
    ------
    BagEvalError
        One line naming the vehicle, its topic, the joints wanted and those seen.

    """
    seen: dict[str, dict[str, None]] = {v.name: {} for v in vehicles}
    for item in inputs.prefix:
        if item.kind == 'joint' and item.vehicle in seen:
            seen[item.vehicle].update(dict.fromkeys(item.msg.name))
    for vehicle in vehicles:
        joints = seen[vehicle.name]
        wanted = list(vehicle.params['vehicle.spin_joint_names'])
        if joints and not set(wanted) & set(joints):
            raise BagEvalError(
                f'vehicle {vehicle.name}: {vehicle.topics.joint_states.topic} has none of its '
                f'wheel joints ({", ".join(wanted)}); its joints are {", ".join(joints)}; list '
                'them in vehicle.spin_joint_names of its params file (vehicles.params_files)'
            )
