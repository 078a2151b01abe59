"""
Diagnostics of the terrain_soil node: loop timing, inputs, soil grid.

:class:`LoopStats` accounts for the loop core's ticks on the node (wall time of
each tick's work and model step, overruns, late ticks, exceptions of callbacks);
:func:`diagnostic_statuses` turns them, the input tracker and the soil grid into
the entries of ``/diagnostics``, and :func:`diagnostic_array` into the message.
The loop entry says what limits the rate: slow model steps, a ``/clock`` that
advances in steps longer than the period, or a ``/clock`` that stopped
(:func:`clock_note`); the inputs entry says when the input stamps are in another
time base than the node clock (:func:`time_base_note`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from numpy.typing import NDArray
from std_msgs.msg import Header
from terrain_soil.bridge.inputs import InputTracker
from terrain_soil.bridge.loop import Tick, TickStatus
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import NODE_NAME
from terrain_soil.core.spill import spill_counts

__all__ = [
    'CLOCK_FROZEN_S',
    'WALL_TIME_MIN_S',
    'LoopStats',
    'Status',
    'clock_note',
    'diagnostic_array',
    'diagnostic_statuses',
    'input_status',
    'period_error_p99_s',
    'time_base_note',
]

# A tick that comes this many periods after the previous one is counted as late.
_LATE_FACTOR = 1.5
# Tick intervals kept per window for its period error, at most (100 s at 1 kHz, should the
# diagnostics not take the window for that long) [-].
_MAX_WINDOW_INTERVALS = 100_000
#: Stamps from this on are wall time (seconds since 1970, after 2001-09-09); below, sim time [s].
WALL_TIME_MIN_S = 1e9
#: Under sim time, a node clock that has not moved for this long (steady time) has stopped [s].
CLOCK_FROZEN_S = 1.0


# --- loop statistics ------------------------------------------------------------------
@dataclass
class LoopStats:
    """
    Timing and error counts of the update loop, in total and per diagnostics window.

    Attributes
    ----------
    period_s : float
        Target tick period [s].
    ticks, overruns, late_ticks, model_errors, stale_ticks, clock_resets : int
        Totals since start: ticks; ticks whose work took longer than the period;
        ticks more than 1.5 periods after the previous one; ModelErrors caught;
        ticks with stale or missing inputs; jumps back of the node clock.
    callback_errors : int
        Exceptions out of callbacks that the node caught and survived.

    """

    period_s: float
    ticks: int = 0
    overruns: int = 0
    late_ticks: int = 0
    model_errors: int = 0
    stale_ticks: int = 0
    clock_resets: int = 0
    callback_errors: int = 0
    last_model_error: str = ''
    last_callback_error: str = ''
    last_tick_s: float | None = None
    _window: dict[str, float] = field(default_factory=dict)
    # Node clock between the ticks of the window, for its period error [s].
    _window_dt_s: list[float] = field(default_factory=list, repr=False, compare=False)
    # The loop records, the diagnostics take the window and other callbacks count errors,
    # each on a thread of its own.
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def __post_init__(self) -> None:
        self._window = self._empty_window(None)

    @staticmethod
    def _empty_window(start_s: float | None) -> dict[str, float]:
        return {
            'start_s': math.nan if start_s is None else start_s,
            'ticks': 0,
            'steps': 0,
            'step_sum_s': 0.0,
            'step_max_s': 0.0,
            'work_sum_s': 0.0,
            'work_max_s': 0.0,
            'overruns': 0,
            'model_errors': 0,
            'stale_ticks': 0,
            'dt_sum_s': 0.0,
            'callback_errors': 0,
        }

    def record_callback_error(self, text: str) -> None:
        """Count an exception that came out of a callback; ``text`` says where and what."""
        with self._lock:
            self.callback_errors += 1
            self._window['callback_errors'] += 1
            self.last_callback_error = text

    def record(self, tick: Tick, work_s: float, step_s: float | None) -> None:
        """
        Account for one tick of the loop core.

        Parameters
        ----------
        tick : Tick
            What the update did; a clock reset starts the window over.
        work_s : float
            Wall time of the tick's work, publishing included [s].
        step_s : float or None
            Wall time of the model step, None when the model did not step [s].

        """
        with self._lock:
            self._record(tick, work_s, step_s)

    def _record(self, tick: Tick, work_s: float, step_s: float | None) -> None:
        if tick.status is TickStatus.CLOCK_RESET:
            self.clock_resets += 1
            self.last_tick_s = tick.time_s
            self._window = self._empty_window(tick.time_s)
            self._window_dt_s = []
            return
        if math.isnan(self._window['start_s']):
            self._window['start_s'] = tick.time_s - tick.dt_s
        if self.last_tick_s is not None and tick.dt_s > _LATE_FACTOR * self.period_s:
            self.late_ticks += 1
        self.last_tick_s = tick.time_s
        stale = tick.status is TickStatus.STALE
        model_error = tick.error
        w = self._window
        self.ticks += 1
        w['ticks'] += 1
        w['dt_sum_s'] += tick.dt_s
        if len(self._window_dt_s) < _MAX_WINDOW_INTERVALS:
            self._window_dt_s.append(tick.dt_s)
        w['work_sum_s'] += work_s
        w['work_max_s'] = max(w['work_max_s'], work_s)
        if work_s > self.period_s:
            self.overruns += 1
            w['overruns'] += 1
        if step_s is not None:
            w['steps'] += 1
            w['step_sum_s'] += step_s
            w['step_max_s'] = max(w['step_max_s'], step_s)
        if stale:
            self.stale_ticks += 1
            w['stale_ticks'] += 1
        if model_error is not None:
            self.model_errors += 1
            w['model_errors'] += 1
            self.last_model_error = model_error

    def take_window(self, now_s: float) -> dict[str, float]:
        """
        Return the statistics of the window that ends at ``now_s``, and start a new one.

        Returns
        -------
        dict
            ``achieved_rate_hz`` (ticks per second of node clock), ``step_mean_s``,
            ``step_max_s``, ``work_mean_s``, ``work_max_s``, ``overruns``,
            ``model_errors``, ``stale_ticks``, ``ticks``, ``tick_dt_mean_s`` (node
            clock between ticks, 0 without ticks), ``period_error_p99_s`` (99th
            percentile of the difference between the node clock between ticks and
            the period, 0 without ticks), ``callback_errors``.

        """
        with self._lock:
            w, self._window = self._window, self._empty_window(now_s)
            dt_s, self._window_dt_s = self._window_dt_s, []
        span_s = now_s - w['start_s']
        ticks = w['ticks']
        return {
            'ticks': ticks,
            'achieved_rate_hz': ticks / span_s if span_s > 0.0 else 0.0,
            'step_mean_s': w['step_sum_s'] / w['steps'] if w['steps'] else 0.0,
            'step_max_s': w['step_max_s'],
            'work_mean_s': w['work_sum_s'] / ticks if ticks else 0.0,
            'work_max_s': w['work_max_s'],
            'overruns': w['overruns'],
            'model_errors': w['model_errors'],
            'stale_ticks': w['stale_ticks'],
            'tick_dt_mean_s': w['dt_sum_s'] / ticks if ticks else 0.0,
            'period_error_p99_s': period_error_p99_s(dt_s, self.period_s),
            'callback_errors': w['callback_errors'],
        }


def period_error_p99_s(dt_s: Sequence[float] | NDArray, period_s: float) -> float:
    """
    Return the 99th percentile of ``|dt - period|`` over the ticks' intervals ``dt_s``.

    The node clock's interval before each tick against the target period, as a
    simulator sees the loop's regularity; 0 without ticks [s].
    """
    if len(dt_s) == 0:
        return 0.0
    return float(np.percentile(np.abs(np.asarray(dt_s) - period_s), 99))


# --- what limits the loop ---------------------------------------------------------------
def clock_note(sim_time: bool, clock_s: float, frozen_s: float) -> str:
    """
    Say when the node runs on sim time and its clock does not advance; '' otherwise.

    Parameters
    ----------
    sim_time : bool
        True when the node clock follows ``/clock`` (``use_sim_time``).
    clock_s : float
        Node clock now [s].
    frozen_s : float
        Steady (wall) time since the node clock last moved [s].

    Returns
    -------
    str
        E.g. ``/clock stopped (sim time frozen at 12.300 s for 3.0 s wall)``.

    """
    if not sim_time or frozen_s <= CLOCK_FROZEN_S:
        return ''
    if clock_s == 0.0:
        return f'no /clock received in {frozen_s:.1f} s wall (use_sim_time is on): nothing ticks'
    return f'/clock stopped (sim time frozen at {clock_s:.3f} s for {frozen_s:.1f} s wall)'


def time_base_note(
    stamp_s: float, clock_s: float, *, sim_time: bool, tolerance_s: float
) -> tuple[str, str] | None:
    """
    Tell whether an input stamp is in another time base than the node clock, and what to set.

    Stamps and clock readings from :data:`WALL_TIME_MIN_S` on are taken as wall
    time, those below as sim time.

    Parameters
    ----------
    stamp_s : float
        The input's raw ``header.stamp`` [s].
    clock_s : float
        Node clock when it arrived [s].
    sim_time : bool
        True when the node runs on ``/clock`` (``use_sim_time``).
    tolerance_s : float
        Offsets up to this pass, e.g. ``stale_input_timeout_s`` [s].

    Returns
    -------
    tuple of str or None
        (kind, one line saying what to set): kind is ``sim_stamps`` (sim-time stamps,
        node on wall time), ``wall_stamps`` (the reverse), ``no_clock`` (sim time
        and no ``/clock`` yet), ``unstamped`` (stamp 0 or negative) or ``offset``;
        None when the stamp is within ``tolerance_s`` of the clock.

    """
    offset_s = stamp_s - clock_s
    if abs(offset_s) <= tolerance_s:
        return None
    if stamp_s <= 0.0:
        return (
            'unstamped',
            f'inputs are stamped {stamp_s:g} s (no stamp): stamp them with the time of the data',
        )
    if not sim_time and clock_s >= WALL_TIME_MIN_S and stamp_s < WALL_TIME_MIN_S:
        return (
            'sim_stamps',
            f'inputs are stamped in sim time (t={stamp_s:.1f} s) but the node runs on wall '
            'time: start it with -p use_sim_time:=true',
        )
    if sim_time and clock_s == 0.0:
        return (
            'no_clock',
            f'inputs are stamped t={stamp_s:.1f} s but the node runs on sim time and no /clock '
            'has arrived: publish /clock (or set use_sim_time:=false)',
        )
    if sim_time and stamp_s >= WALL_TIME_MIN_S and clock_s < WALL_TIME_MIN_S:
        return (
            'wall_stamps',
            f'inputs are stamped in wall time (t={stamp_s:.1f} s) but the node runs on sim time '
            f'(t={clock_s:.1f} s): set use_sim_time:=false (or publish /clock)',
        )
    return (
        'offset',
        f'input stamps are {offset_s:+.3f} s from the node clock '
        f'(more than {tolerance_s:g} s): check the clock of their publisher',
    )


def _loop_limit(
    window: Mapping[str, float],
    period_s: float,
    rate_hz: float,
    target_rate_hz: float,
    sim_time: bool,
) -> str:
    """Say what holds the loop below its rate: slow steps or a coarse /clock; '' if neither."""
    ms = 1e3
    step_s = window['step_mean_s']
    if step_s > period_s:
        return (
            f'model step {step_s * ms:.0f} ms > period {period_s * ms:g} ms: the rate is not '
            f'held (ticking at {rate_hz:.1f} Hz of {target_rate_hz:g} Hz); lower '
            'update_rate_hz or make steps cheaper (coarser grid.resolution_m, smaller tires)'
        )
    dt_s = window['tick_dt_mean_s']
    if (
        sim_time
        and window['ticks']
        and rate_hz < 0.9 * target_rate_hz
        and dt_s > _LATE_FACTOR * period_s
        and window['work_mean_s'] < period_s
    ):
        return (
            f'ticking at ~{rate_hz:.0f} Hz of {target_rate_hz:g} Hz: the /clock (sim time) '
            f'advances in {dt_s * ms:.0f} ms steps; publish /clock faster or lower '
            'update_rate_hz'
        )
    return ''


# --- diagnostics ----------------------------------------------------------------------
@dataclass(frozen=True)
class Status:
    """One diagnostics entry: level (0 OK, 1 WARN, 2 ERROR), name, message, key-values."""

    level: int
    name: str
    message: str
    values: dict[str, str]


def diagnostic_statuses(
    window: Mapping[str, float],
    loop: LoopStats,
    tracker: InputTracker,
    model: TerrainModel,
    *,
    target_rate_hz: float,
    input_age_s: float,
    stale_timeout_s: float,
    new_rejections: Mapping[str, int],
    pose_topic: str,
    sim_time: bool = False,
    clock_note: str = '',
    time_base_note: str = '',
    observed_rate_hz: float | None = None,
    ticked_by: str = 'timer',
    vehicle: str = '',
) -> list[Status]:
    """
    Build the node's diagnostics: loop timing, inputs, soil grid.

    Parameters
    ----------
    window : Mapping
        :meth:`LoopStats.take_window` of the last diagnostics period.
    loop : LoopStats
        Totals since start.
    tracker : InputTracker
        Rejection counts, ignored joints, missing wheels.
    model : TerrainModel
        Soil grid size and model time.
    target_rate_hz : float
        ``update_rate_hz`` [Hz].
    input_age_s : float
        Age of the oldest needed input at the diagnostics time [s].
    stale_timeout_s : float
        ``stale_input_timeout_s`` [s].
    new_rejections : Mapping
        Rejections per kind since the previous diagnostics.
    pose_topic : str
        Configured separate pose topic, '' for none.
    sim_time : bool, default False
        True when the node runs on ``/clock`` (``use_sim_time``).
    clock_note : str, default ''
        :func:`clock_note` of the node clock, '' when it advances.
    time_base_note : str, default ''
        What :func:`time_base_note` says of the newest inputs, '' when they fit.
    observed_rate_hz : float, optional
        The loop core's measured tick rate; the window's when omitted [Hz].
    ticked_by : str, default 'timer'
        What calls the ticks: 'timer' (the node's timer, on its clock) or 'loop thread'
        (:mod:`terrain_soil.ros.loop_thread`, on a steady clock).
    vehicle : str, default ''
        The fleet vehicle whose tracker this is ('' for the one unnamed vehicle): its
        inputs status is named ``terrain_soil: inputs (<vehicle>)`` (:func:`input_status`
        gives the other vehicles').

    Returns
    -------
    list of Status

    """
    ms = 1e3
    rate_hz = window['achieved_rate_hz'] if observed_rate_hz is None else observed_rate_hz
    limit = _loop_limit(window, loop.period_s, rate_hz, target_rate_hz, sim_time)
    loop_values = {
        'achieved_rate_hz': f'{window["achieved_rate_hz"]:.1f}',
        'target_rate_hz': f'{target_rate_hz:.1f}',
        'step_time_mean_ms': f'{window["step_mean_s"] * ms:.3f}',
        'step_time_max_ms': f'{window["step_max_s"] * ms:.3f}',
        'tick_work_mean_ms': f'{window["work_mean_s"] * ms:.3f}',
        'tick_work_max_ms': f'{window["work_max_s"] * ms:.3f}',
        'overruns': str(int(window['overruns'])),
        'overruns_total': str(loop.overruns),
        'late_ticks_total': str(loop.late_ticks),
        'model_errors_total': str(loop.model_errors),
        'last_model_error': loop.last_model_error,
        'node_clock_resets_total': str(loop.clock_resets),
        'ticks_total': str(loop.ticks),
        'tick_dt_mean_ms': f'{window["tick_dt_mean_s"] * ms:.3f}',
        'period_error_p99_ms': f'{window["period_error_p99_s"] * ms:.3f}',
        'callback_errors': str(int(window['callback_errors'])),
        'callback_errors_total': str(loop.callback_errors),
        'last_callback_error': loop.last_callback_error,
        'clock': clock_note or ('sim time' if sim_time else 'wall time'),
        'rate_limit': limit,
        'ticked_by': ticked_by,
    }
    if window['model_errors']:
        loop_status = Status(
            2,
            f'{NODE_NAME}: loop',
            f'{int(window["model_errors"])} model '
            f'errors, zero forces sent: {loop.last_model_error}',
            loop_values,
        )
    elif window['callback_errors']:
        loop_status = Status(
            1,
            f'{NODE_NAME}: loop',
            f'{int(window["callback_errors"])} callback errors caught, the node carries on: '
            f'{loop.last_callback_error}',
            loop_values,
        )
    elif clock_note:
        loop_status = Status(1, f'{NODE_NAME}: loop', clock_note, loop_values)
    elif limit:
        loop_status = Status(1, f'{NODE_NAME}: loop', limit, loop_values)
    elif window['overruns'] or window['achieved_rate_hz'] < 0.9 * target_rate_hz:
        loop_status = Status(
            1,
            f'{NODE_NAME}: loop',
            f'{window["achieved_rate_hz"]:.1f} Hz of {target_rate_hz:.1f} Hz, '
            f'{int(window["overruns"])} overruns',
            loop_values,
        )
    else:
        loop_status = Status(
            0, f'{NODE_NAME}: loop', f'{window["achieved_rate_hz"]:.1f} Hz', loop_values
        )

    inputs_status = input_status(
        tracker,
        window,
        loop,
        input_age_s=input_age_s,
        stale_timeout_s=stale_timeout_s,
        new_rejections=new_rejections,
        pose_topic=pose_topic,
        time_base_note=time_base_note,
        vehicle=vehicle,
    )

    grid = model.grid
    soil_values = {
        'grid_memory_bytes': str(grid.memory_bytes),
        'grid_memory_mib': f'{grid.memory_bytes / 2**20:.1f}',
        'tiles': str(grid.n_tiles),
        'resolution_m': f'{grid.resolution_m:g}',
        'model_time_s': f'{model.time_s:.3f}',
    }
    soil_values.update({f'tiles_{k}': str(n) for k, n in spill_counts(grid).items()})
    message = f'{soil_values["grid_memory_mib"]} MiB in {grid.n_tiles} tiles'
    if 'tiles_on_disk' in soil_values:
        message += f', {soil_values["tiles_on_disk"]} on disk'
    note = model.spill_note
    soil_values['spill_note'] = note or ''
    soil_status = Status(1 if note else 0, f'{NODE_NAME}: soil', note or message, soil_values)
    return [loop_status, inputs_status, soil_status]


def input_status(
    tracker: InputTracker,
    window: Mapping[str, float],
    loop: LoopStats,
    *,
    input_age_s: float,
    stale_timeout_s: float,
    new_rejections: Mapping[str, int],
    pose_topic: str,
    time_base_note: str = '',
    vehicle: str = '',
) -> Status:
    """
    Build the inputs status of one vehicle (see :func:`diagnostic_statuses`).

    ``vehicle`` names a fleet's vehicle ('' for the one unnamed vehicle): the status is
    then ``terrain_soil: inputs (<vehicle>)``, one per vehicle in the one array.
    """
    name = f'{NODE_NAME}: inputs' + (f' ({vehicle})' if vehicle else '')
    pose_source = (
        'integrated odometry twist'
        if tracker.integrating_twist
        else (pose_topic or 'odometry pose')
    )
    input_values = {
        'input_age_s': f'{input_age_s:.3f}' if math.isfinite(input_age_s) else 'inf',
        'stale_input_timeout_s': f'{stale_timeout_s:.3f}',
        'stale_ticks': str(int(window['stale_ticks'])),
        'stale_ticks_total': str(loop.stale_ticks),
        'pose_source': pose_source,
        'ignored_joints': ','.join(sorted(tracker.ignored_joints)),
        'missing_wheels': ','.join(tracker.missing_wheels()),
        'last_rejection': tracker.last_rejection.detail if tracker.last_rejection else '',
    }
    counts = dict(tracker.counts)
    input_values['input_clock_resets_total'] = str(counts.pop('clock_reset', 0))
    # A confirmed relocation is taken, not rejected.
    input_values['input_relocations_total'] = str(counts.pop('relocated', 0))
    input_values['ignored_joints_dropped'] = str(tracker.ignored_joints_dropped)
    input_values.update({f'rejected.{kind}': str(n) for kind, n in sorted(counts.items())})
    new_resets = new_rejections.get('clock_reset', 0)
    new_rejections = {
        k: n for k, n in new_rejections.items() if k not in ('clock_reset', 'relocated')
    }
    n_new = sum(new_rejections.values())
    input_values['time_base'] = time_base_note
    if time_base_note:
        inputs_status = Status(
            1, name, f'{time_base_note}: zero forces', input_values
        )
    elif abs(input_age_s) > stale_timeout_s:
        # Stamps ahead of the clock are rejected (stamp_ahead), so the age reads inf then.
        ahead = new_rejections.get('stamp_ahead', 0) > 0
        why = (
            'inputs stamped ahead of the node clock are rejected (use_sim_time?)'
            if ahead
            else f'inputs stale (age {input_values["input_age_s"]} s > {stale_timeout_s:g} s)'
        )
        inputs_status = Status(1, name, why + ': zero forces', input_values)
    elif new_resets:
        inputs_status = Status(
            1,
            name,
            f'input stamps jumped back {new_resets} time(s) (simulator reset): soil reset',
            input_values,
        )
    elif n_new:
        kinds = ', '.join(f'{k} x{n}' for k, n in sorted(new_rejections.items()))
        inputs_status = Status(
            1,
            name,
            f'{n_new} inputs rejected ({kinds}): {input_values["last_rejection"]}',
            input_values,
        )
    elif input_values['missing_wheels']:
        inputs_status = Status(
            1,
            name,
            f'no spin rate yet for {input_values["missing_wheels"]}',
            input_values,
        )
    else:
        inputs_status = Status(0, name, 'ok', input_values)

    return inputs_status


def diagnostic_array(statuses: list[Status], stamp: object) -> DiagnosticArray:
    """
    Build the ``/diagnostics`` message of ``statuses``, stamped ``stamp``.

    ``stamp`` is a builtin_interfaces/Time.
    """
    return DiagnosticArray(
        header=Header(stamp=stamp),
        status=[
            DiagnosticStatus(
                level=bytes([s.level]),
                name=s.name,
                message=s.message,
                hardware_id=NODE_NAME,
                values=[KeyValue(key=k, value=v) for k, v in s.values.items()],
            )
            for s in statuses
        ],
    )
