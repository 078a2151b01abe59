"""
The demo convoy: several vehicles that drive one scenario's path a fixed distance apart.

``terrain-soil-demo --convoy 4`` names four vehicles ``lead, v2, v3, v4`` (the node's
``vehicles.names``) and starts them at the same time on one straight line: vehicle k
(0 for the leader) stands ``k * gap_m`` behind the scenario's start along the tangent of
the first leg and drives that approach, then the scenario's legs, then a straight exit of
``(n - 1 - k) * gap_m`` and its braking distance along the last leg's end tangent.
Every vehicle so drives the whole scenario and the same total length, with the same
speed plan in time: open loop the gaps along the path stay ``gap_m`` exactly, and no
vehicle ends where another stands.
The followers roll in the leader's ruts on every metre of the scenario.

A vehicle that waits and starts from the leader's start point when the leader has gone
``k * gap_m`` drives the same path, but its gap grows by its run-up (``v^2 / 2a``, 6.8 m
at 4.5 m/s) and it ends where the leader stands; hence the approach instead.

Pure kinematics (NumPy and the scenarios); the demo vehicle and the demo runner are the
adapters.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from terrain_soil.demo.scenarios import Leg, Scenario, ScenarioError

__all__ = ['CONVOY_GAP_M', 'ConvoyMember', 'convoy_names', 'convoy_plan']

#: Path distance between consecutive vehicles of the demo convoy (issue 13) [m].
CONVOY_GAP_M = 25.0

#: Largest convoy of the demo (its node steps every wheel of every vehicle each tick).
MAX_CONVOY = 8


@dataclass(frozen=True)
class ConvoyMember:
    """
    One vehicle of a convoy.

    Attributes
    ----------
    name : str
        Its name in ``vehicles.names`` (topic namespace ``/<name>/``).
    index : int
        Place in the convoy, 0 for the leader.
    scenario : Scenario
        What it drives: approach, the scenario's legs, exit.
    start_pose : (float, float, float)
        Base pose where it starts: x [m], y [m], yaw [rad].
    path_start_m : float
        Where it starts on the common path, from the scenario's start, ``-index * gap_m``
        [m].

    """

    name: str
    index: int
    scenario: Scenario
    start_pose: tuple[float, float, float]
    path_start_m: float


def convoy_names(count: int) -> list[str]:
    """
    Return the vehicle names of a convoy of ``count``: ``lead``, ``v2``, ``v3``, ...

    Raises
    ------
    ScenarioError
        For fewer than 2 or more than :data:`MAX_CONVOY` vehicles.

    """
    if not 2 <= count <= MAX_CONVOY:
        raise ScenarioError(
            f'--convoy takes 2 to {MAX_CONVOY} vehicles, got {count}; use --convoy 4 for the '
            'four-vehicle convoy'
        )
    return ['lead'] + [f'v{k}' for k in range(2, count + 1)]


def convoy_plan(
    scenario: Scenario,
    count: int,
    *,
    gap_m: float = CONVOY_GAP_M,
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> list[ConvoyMember]:
    """
    Plan a convoy of ``count`` vehicles ``gap_m`` apart along the path of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The leader's path; its legs must be driven in one direction at one speed, so that
        every vehicle's speed plan is the same in time (a stop or a speed change would
        come at a different time for each and change the gaps).
    count : int
        Number of vehicles, 2 to :data:`MAX_CONVOY`.
    gap_m : float, default CONVOY_GAP_M
        Path distance between consecutive vehicles, > 0 [m].
    start_pose : (float, float, float), default (0, 0, 0)
        Where the scenario starts (the leader's base pose): x [m], y [m], yaw [rad].

    Returns
    -------
    list of ConvoyMember
        Leader first.

    Raises
    ------
    ScenarioError
        For a bad count or gap, or a scenario with more than one leg speed.

    """
    names = convoy_names(count)
    if not (gap_m > 0.0 and math.isfinite(gap_m)):
        raise ScenarioError(f'--convoy-gap-m must be a positive distance, got {gap_m!r}')
    speeds = {leg.speed_m_s for leg in scenario.legs}
    if len(speeds) != 1:
        raise ScenarioError(
            f'scenario {scenario.name} changes speed or direction between legs; a convoy '
            'keeps its gaps only at one speed (use e.g. figure_eight)'
        )
    speed = speeds.pop()
    x, y, yaw = (float(v) for v in start_pose)
    # Behind the start in the direction of travel: ahead of it for a reversing path.
    back = math.copysign(1.0, speed)
    # The runner brakes for the end only on the last leg: every exit holds the whole braking
    # distance, so that all brake at one time, as they accelerate at one time.
    stop_m = speed**2 / (2.0 * scenario.decel_m_s2) + 1.0
    members = []
    for k, name in enumerate(names):
        approach_m, exit_m = k * gap_m, (count - 1 - k) * gap_m + stop_m
        legs = (
            (Leg(approach_m, 0.0, speed),) if approach_m > 0.0 else ()
        ) + scenario.legs + (Leg(exit_m, 0.0, speed),)
        members.append(
            ConvoyMember(
                name=name,
                index=k,
                scenario=Scenario(
                    f'{scenario.name}@{name}',
                    f'{scenario.description} ({name}, {approach_m:g} m behind the leader)',
                    legs,
                    accel_m_s2=scenario.accel_m_s2,
                    decel_m_s2=scenario.decel_m_s2,
                ),
                start_pose=(
                    x - back * approach_m * math.cos(yaw),
                    y - back * approach_m * math.sin(yaw),
                    yaw,
                ),
                path_start_m=-approach_m,
            )
        )
    return members
