"""
One tick of a fleet evaluation into the outputs: each vehicle's rows into the log and the bag.

With ``vehicles.names`` (:mod:`terrain_soil.bag.fleet_inputs`) every tick of
:class:`~terrain_soil.bridge.loop.LoopCore` holds one
:class:`~terrain_soil.bridge.lanes.LaneTick` per vehicle: :func:`record_fleet_tick`
writes them into a :class:`~terrain_soil.report.fleet_log.FleetLog` (wheels.csv over all
wheels as ``<vehicle>/<wheel>``, each vehicle's totals) and into the output bag, on each
vehicle's own topics (``/terrain_soil/<name>/...``), as the node publishes them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from terrain_soil.bag.reader import TopicSelection
from terrain_soil.bridge.lanes import TickStatus
from terrain_soil.bridge.loop import LoopCore, Tick
from terrain_soil.report.fleet_log import FleetLog

__all__ = ['fleet_topics_summary', 'merged_counts', 'record_fleet_tick']


def record_fleet_tick(
    log: FleetLog, writer: Any, core: LoopCore, tick: Tick, time_s: float
) -> None:
    """
    Add one tick of every vehicle to ``log`` and write its messages with ``writer``.

    Parameters
    ----------
    log : FleetLog
        The run's log.
    writer : OutputBagWriter or BackgroundBagWriter
        Made with the fleet's ``vehicles``, in the order of ``core.lanes``.
    core : LoopCore
        The loop (its lanes' trackers give the poses and speeds).
    tick : Tick
        The tick (not a clock reset).
    time_s : float
        Time of the tick from the start of the run [s].

    """
    lanes = core.lanes
    results = [lane_tick.result for lane_tick in tick.lanes]
    log.add(
        time_s,
        results,
        [lane.tracker.vehicle_pose() for lane in lanes],
        [lane_tick.status is TickStatus.STALE for lane_tick in tick.lanes],
        speeds_m_s=[lane.tracker.body_speed_m_s() for lane in lanes],
    )
    # The writer numbers the wheels of all vehicles in one row.
    wheels = [
        lane.offset + k
        for lane, lane_tick in zip(lanes, tick.lanes)
        for k in lane_tick.wrench_wheels
    ]
    writer.write_fleet_step(tick.time_ns, results, wrench_wheels=wheels)


def fleet_topics_summary(selections: Mapping[str, TopicSelection]) -> dict[str, dict[str, str]]:
    """Return summary.json's ``topics`` of a fleet: each vehicle's input topics ('' for none)."""
    return {
        name: {
            'joint_states': s.joint_topic,
            'odometry': s.odom_topic,
            'pose': s.pose_topic,
        }
        for name, s in selections.items()
    }


def merged_counts(core: LoopCore) -> dict[str, int]:
    """Return the input rejections of all vehicles together, by kind."""
    counts: dict[str, int] = {}
    for lane in core.lanes:
        for kind, n in lane.tracker.counts.items():
            counts[kind] = counts.get(kind, 0) + n
    return counts
