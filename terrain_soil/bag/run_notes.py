"""
The notes of an evaluation run about its inputs: one line each, for summary.json and stderr.

What the input trackers of :class:`~terrain_soil.bridge.loop.LoopCore` saw over a bag
(assumed rolling, ignored joints, an integrated twist, rejections, wheels never seen),
the input resets and the gaps skipped. With several vehicles (``vehicles.names``) a
tracker's lines start with ``vehicle <name>:``; with one they read as they always have.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from terrain_soil.bridge.loop import LoopCore
from terrain_soil.bridge.rolling import ASSUMED_ROLLING_NOTE

__all__ = ['run_notes']


def run_notes(
    core: LoopCore,
    joint_topics: Mapping[str, str],
    *,
    start_ns: int,
    gaps: Sequence[tuple[int, int]],
    all_stale: bool,
    stale_timeout_s: float,
) -> list[str]:
    """
    Return the notes of a run about its inputs, in the order summary.json gives them.

    Parameters
    ----------
    core : LoopCore
        The loop after the run (its lanes' trackers, its input resets).
    joint_topics : mapping of str to str
        Each vehicle's JointState topic ('' for none), by name ('' for one vehicle).
    start_ns : int
        Time zero of the run [ns].
    gaps : sequence of (int, int)
        ``(skipped time, receive time before it)`` of each gap skipped [ns].
    all_stale : bool
        Every step had stale or missing inputs.
    stale_timeout_s : float
        ``stale_input_timeout_s`` [s].

    Returns
    -------
    list of str

    """
    notes: list[str] = []
    lanes = [(f'vehicle {lane.name}: ' if lane.name else '', lane) for lane in core.lanes]
    if core.tracker.assume_rolling:
        notes.append(ASSUMED_ROLLING_NOTE)
    for who, lane in lanes:
        tracker = lane.tracker
        if tracker.assume_rolling and joint_topics.get(lane.name):
            notes.append(
                f'{who}joint states: spin rates of {joint_topics[lane.name]} ignored (assumed '
                'rolling); their steer angles used'
            )
        if tracker.ignored_joints:
            ignored = ', '.join(sorted(tracker.ignored_joints))
            notes.append(f'{who}joint states: ignored non-wheel joints {ignored}')
        if tracker.integrating_twist:
            notes.append(f'{who}odometry: pose is zero or frozen; integrated the twist')
    if core.input_reset_log:
        notes.append(core.input_reset_note(start_ns))
    if gaps:
        longest_ns, from_ns = max(gaps)
        notes.append(
            f'skipped {len(gaps)} gap(s) in the inputs, longest {longest_ns * 1e-9:.2f} s at '
            f't={(from_ns - start_ns) * 1e-9:.2f} s: nothing written for them, the soil relaxed '
            'over them'
        )
    if all_stale:
        no_velocity = any(
            lane.tracker.counts.get('missing_velocity') and lane.tracker.missing_wheels()
            for _, lane in lanes
        )
        cause = (
            'joint states have no velocity for the wheel joints'
            if no_velocity
            else "check the bag's stamps"
        )
        notes.append(
            f'every step had stale or missing inputs (older than {stale_timeout_s:g} s): '
            f'zero forces throughout; {cause}'
        )
    for who, lane in lanes:
        counts = lane.tracker.counts
        if counts:
            counted = ', '.join(f'{kind} {n}' for kind, n in sorted(counts.items()))
            notes.append(f'{who}input rejections: {counted}')
    for who, lane in lanes:
        missing = lane.tracker.missing_wheels()
        if missing:
            notes.append(f'{who}joint states: no spin joint seen for {", ".join(missing)}')
    return notes
