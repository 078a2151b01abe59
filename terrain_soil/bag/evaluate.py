"""
Offline evaluation of a recorded drive for ``terrain-soil-eval`` (:mod:`terrain_soil.bag.cli`).

:func:`evaluate_bag` reads a rosbag2 recording (MCAP or sqlite3,
:mod:`terrain_soil.bag.reader`) and feeds its JointState, Odometry and optional
PoseStamped messages to the node's own :class:`~terrain_soil.bridge.loop.LoopCore`,
ticked at a fixed rate in bag time (the bag's receive timestamps, the clock
``ros2 bag play --clock`` would publish) from the first message on. The core
decides everything the node would: step or zero forces on stale inputs, which
wrenches and soil-map chunks go out on each tick, a reset on a clock jump. Into
the output folder it writes:

- ``outputs/``: a rosbag2 (MCAP) with the node's output topics
  (:mod:`terrain_soil.bag.writer`);
- ``wheels.csv``: one row per wheel per step (with ``soil.map_file``, each wheel's
  ``terrain_code`` last);
- ``summary.json``: distance, duration, energy per wheel and mechanism, power,
  sinkage, slide-out margin and the input rejections (with a map, ``per_code``: energy
  and distance per terrain code);
- ``sinkage.png``, ``power.png``, ``energy.png``, ``rut_map.png``
  (:mod:`terrain_soil.report`).

The bag is read, checked, stepped and written in one pass: messages are decoded as
the ticks reach them and wheels.csv is streamed, so that memory does not grow with
the bag's length (``benchmarks/eval_memory.py`` measures it). A gap in the inputs
longer than ``stale_input_timeout_s`` is skipped (nothing is written for it, the
soil relaxes over it in one go) instead of being stepped through.

Every output is a function of the bag and the parameters only (no wall-clock
values, fixed PNG metadata), so two runs give identical bytes. A bag that
cannot be evaluated is refused with a :class:`~terrain_soil.bag.errors.BagEvalError`.

It never destroys what the user owns (:func:`check_out_dir`): a folder holding
anything it did not write is refused, and so is one around, inside or equal to the
input bag; its own previous result (``summary.json`` with ``"tool": "terrain-soil-eval"``)
is replaced only with ``force``. Everything is first written into a temporary folder
inside the output folder and renamed into place only when whole, so that a full disk,
a kill or an interrupt leaves the previous result or none.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator, Mapping
import contextlib
from dataclasses import dataclass
import json
import math
import multiprocessing
import os
from pathlib import Path
import shutil
import time
from typing import Any, NamedTuple, TextIO

from terrain_soil.bag.errors import BagEvalError
from terrain_soil.bag.fleet_eval import fleet_topics_summary, merged_counts, record_fleet_tick
from terrain_soil.bag.fleet_inputs import check_fleet_joints, fleet_in_bag, FleetTopics
from terrain_soil.bag.reader import BagInputs, InputMessage, open_inputs, read_robot_description
from terrain_soil.bag.run_notes import run_notes
from terrain_soil.bag.writer import (
    BackgroundBagWriter,
    OUTPUT_BAG_NAME,
    OutputBagWriter,
    VehicleOutputs,
)
from terrain_soil.bridge.loop import LoopCore, TickStatus
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.bridge.vehicle_description import (
    params_from_description,
    ROBOT_DESCRIPTION_TOPIC,
)
from terrain_soil.core.params import ParamError, SCHEMA, TerrainParams
from terrain_soil.core.spill import spill_counts
from terrain_soil.core.terrain_codes_out import code_names
from terrain_soil.report.fleet_log import FleetLog
from terrain_soil.report.log import ResultLog
from terrain_soil.report.outputs import PLOT_NAMES, write_outputs
from terrain_soil.report.summary import summarize

__all__ = ['RESULT_NAMES', 'TOOL', 'EvalResult', 'check_out_dir', 'evaluate_bag']

#: The ``tool`` of the summary.json this tool writes: the marker of its results.
TOOL = 'terrain-soil-eval'
#: Everything a result of this tool holds.
RESULT_NAMES = (OUTPUT_BAG_NAME, 'wheels.csv', 'summary.json', *PLOT_NAMES)
# The temporary folder a run writes into (and a killed run may leave behind).
_STAGE_PREFIX = '.terrain-soil-eval-tmp-'
# What the output bag folder holds (the MCAP file is named after the folder).
_BAG_FILES = ('metadata.yaml', f'{OUTPUT_BAG_NAME}.mcap')
#: Rows of the result log kept for the plots (about twice this many); wheels.csv gets all.
PLOT_ROWS = 4_000


# --- the output folder ----------------------------------------------------------------
def _shown(names: list[str]) -> str:
    return ', '.join(names[:5]) + (', ...' if len(names) > 5 else '')


def _is_ours(summary_path: Path) -> bool:
    """Tell whether ``summary_path`` is a summary.json this tool wrote."""
    try:
        document = json.loads(summary_path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(document, dict) and document.get('tool') == TOOL


def _within(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _looks_like_bag(path: Path) -> bool:
    """Tell whether ``path`` is a folder the reader would take for a rosbag2."""
    return path.is_dir() and (
        (path / 'metadata.yaml').is_file() or any(path.glob('*.mcap')) or any(path.glob('*.db3'))
    )


def check_out_dir(bag: str | Path, out_dir: str | Path, *, force: bool = False) -> None:
    """
    Refuse an output folder whose writing would destroy something, touching nothing.

    Parameters
    ----------
    bag : str or Path
        The input bag.
    out_dir : str or Path
        The output folder; it need not exist. An empty string is refused (it would
        mean the working directory).
    force : bool, default False
        Allow replacing a previous result of this tool.

    Raises
    ------
    BagEvalError
        When ``out_dir`` is empty, is or is inside the input bag, holds the input bag,
        is not a folder, holds anything this tool did not write, or holds a previous
        result and ``force`` is False.

    """
    if not str(out_dir).strip():
        raise BagEvalError('--out is empty; give an output folder')
    out = Path(out_dir)
    where, real_bag = out.resolve(), Path(bag).resolve()
    # A folder that is no bag is left to the reader, which says what it holds.
    is_bag = _looks_like_bag(real_bag)
    if is_bag and _within(where, real_bag):
        raise BagEvalError(
            f'--out {out} is the input bag {bag} or inside it; choose a folder outside the bag'
        )
    if is_bag and _within(real_bag, where):
        raise BagEvalError(
            f'the input bag {bag} is inside --out {out}; choose a folder that does not hold it'
        )
    if not out.exists():
        return
    if not out.is_dir():
        raise BagEvalError(f'--out {out} exists and is not a folder; give a folder')
    try:
        entries = sorted(os.listdir(out))
        bag_entries = (
            sorted(os.listdir(out / OUTPUT_BAG_NAME))
            if (out / OUTPUT_BAG_NAME).is_dir()
            else list(_BAG_FILES)
        )
    except OSError as err:
        raise BagEvalError(f'--out {out} cannot be read: {err.strerror or err}') from None
    foreign = [n for n in entries if n not in RESULT_NAMES and not n.startswith(_STAGE_PREFIX)]
    foreign += [f'{OUTPUT_BAG_NAME}/{n}' for n in bag_entries if n not in _BAG_FILES]
    if (out / OUTPUT_BAG_NAME).exists() and not (out / OUTPUT_BAG_NAME).is_dir():
        foreign.append(OUTPUT_BAG_NAME)
    if foreign:
        raise BagEvalError(
            f'--out {out} holds files terrain-soil-eval did not write ({_shown(foreign)}); '
            'choose an empty or new folder'
        )
    if not entries:
        return
    if not _is_ours(out / 'summary.json'):
        raise BagEvalError(
            f'--out {out} holds {_shown(entries)}, which terrain-soil-eval did not write '
            '(no summary.json of it); choose an empty or new folder'
        )
    if not force:
        raise BagEvalError(
            f'--out {out} holds a previous result of terrain-soil-eval; pass --force to replace it'
        )


def _make_out_dir(out: Path) -> bool:
    """Create ``out`` when missing; True when it was created."""
    if out.is_dir():
        return False
    try:
        out.mkdir(parents=True)
    except OSError as err:
        raise BagEvalError(f'--out {out} cannot be created: {err.strerror or err}') from None
    return True


def _commit(stage: Path, out: Path) -> None:
    """
    Move a whole result from ``stage`` into ``out``, replacing a previous one.

    Renames only (no writing), so nothing here needs disk space; summary.json, the
    marker, goes last. Files of the previous result this one lacks (the plots of a run
    with plots) and temporary folders of killed runs are removed.
    """
    bag = out / OUTPUT_BAG_NAME
    aside = stage / f'previous-{OUTPUT_BAG_NAME}'
    if bag.exists():
        # A folder cannot be replaced by a rename: the previous bag is moved aside.
        os.rename(bag, aside)
    try:
        os.rename(stage / OUTPUT_BAG_NAME, bag)
    except BaseException:
        if aside.exists():
            os.rename(aside, bag)
        raise
    written = set(os.listdir(stage))
    for name in sorted(written - {'summary.json'}) + ['summary.json']:
        if name in RESULT_NAMES:
            os.replace(stage / name, out / name)
    for name in RESULT_NAMES:
        if name != OUTPUT_BAG_NAME and name not in written:
            (out / name).unlink(missing_ok=True)
    for name in os.listdir(out):
        if name.startswith(_STAGE_PREFIX) and out / name != stage:
            shutil.rmtree(out / name, ignore_errors=True)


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
        # The total is estimated from the bag's index: clip to it.
        done = min(done, self.total)
        permille = 1000 * done // self.total
        if permille == self._shown:
            return
        self._shown = permille
        filled = 30 * done // self.total
        self.stream.write(
            f'\r[{"#" * filled}{"." * (30 - filled)}] {permille / 10:5.1f}% '
            f'{done}/{self.total} steps'
        )
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None:
            self.stream.write('\n')
            self.stream.flush()


def _check_wheel_joints(inputs: BagInputs, params: TerrainParams) -> None:
    """
    Refuse a bag whose JointState names none of the parameters' wheel spin joints.

    Decided on the joint-state messages read ahead (``inputs.prefix``, the first
    :data:`~terrain_soil.bag.reader.PREFIX_JOINT_MESSAGES`); when the read-ahead holds
    none, the end of the run names the wheels never seen instead.
    """
    seen: dict[str, None] = {}
    for item in inputs.prefix:
        if item.kind == 'joint':
            seen.update(dict.fromkeys(item.msg.name))
    if not seen:
        return
    wanted = list(params['vehicle.spin_joint_names'])
    if not set(wanted) & set(seen):
        raise BagEvalError(
            f"{inputs.selection.joint_topic} has none of the parameters' wheel joints "
            f'({", ".join(wanted)}); its joints are {", ".join(seen) or "none"}; list them in '
            'vehicle.spin_joint_names of the parameters file'
        )


_RATE_RANGE_HZ = next(
    (spec.min_value, spec.max_value) for spec in SCHEMA if spec.name == 'update_rate_hz'
)


class _PlannedTick(NamedTuple):
    """One tick of the evaluation and the input messages taken just before it."""

    #: Number of the tick on the lattice ``start + round(k * step)`` (skipped ticks count).
    k: int
    #: Bag time of the tick [ns].
    now_ns: int
    #: Input messages received since the previous tick, up to ``now_ns``.
    batch: list[InputMessage]
    #: Time skipped just before this tick (a gap in the inputs), 0 for none [ns].
    skipped_ns: int = 0
    #: Receive time of the last input message before that gap [ns].
    gap_from_ns: int = 0


def _lattice_ns(start_ns: int, step_ns: float, k: int) -> int:
    return start_ns + int(round(k * step_ns))


def _n_steps(start_ns: int, step_ns: float, end_ns: int) -> int:
    """Count the steps after the first tick up to ``end_ns``: ticks are 0..n_steps [-]."""
    return int((end_ns - start_ns) // step_ns)


def _plan_ticks(
    messages: Iterator[InputMessage], start_ns: int, step_ns: float, gap_ns: float
) -> Iterator[_PlannedTick]:
    """
    Yield the ticks of a bag and the messages taken before each, reading the bag as it goes.

    The ticks are those of today's node on the bag's clock: at the first message and
    every step after it, up to the last message's receive time. Only the messages
    of about one step are held ahead (to know whether the next tick exists and what
    it takes). When no message arrives for longer than ``gap_ns``, the ticks of the
    gap are skipped: the next tick is the first on the lattice at or after the next
    message, and ``skipped_ns`` says how long the gap was skipped for (from the tick
    before it to the lattice tick just before the resuming one, so that the resuming
    tick is one step after it).
    """
    pending: deque[InputMessage] = deque()
    latest_ns = start_ns
    last_taken_ns = start_ns
    exhausted = False
    k = 0
    skipped_ns = gap_from_ns = 0
    while True:
        now_ns = _lattice_ns(start_ns, step_ns, k)
        # Read until the tick is known to exist and every message up to it is in.
        while not exhausted and (
            _n_steps(start_ns, step_ns, latest_ns) < k or latest_ns <= now_ns
        ):
            item = next(messages, None)
            if item is None:
                exhausted = True
            else:
                pending.append(item)
                latest_ns = item.log_time_ns
        if _n_steps(start_ns, step_ns, latest_ns) < k:
            return
        batch = []
        while pending and pending[0].log_time_ns <= now_ns:
            batch.append(pending.popleft())
        if batch:
            last_taken_ns = batch[-1].log_time_ns
        yield _PlannedTick(k, now_ns, batch, skipped_ns, gap_from_ns)
        skipped_ns = gap_from_ns = 0
        k += 1
        if pending and pending[0].log_time_ns - last_taken_ns > gap_ns:
            next_ns = pending[0].log_time_ns
            resume = max(k, int((next_ns - start_ns) // step_ns))
            while _lattice_ns(start_ns, step_ns, resume) < next_ns:
                resume += 1
            if resume > k:
                skipped_ns = _lattice_ns(start_ns, step_ns, resume - 1) - now_ns
                gap_from_ns = last_taken_ns
                k = resume


def _check_span(bag: str | Path, inputs: BagInputs, step_ns: float, rate: float) -> None:
    """Refuse a bag whose inputs span less than one step."""
    if _n_steps(inputs.start_ns, step_ns, inputs.end_ns) == 0:
        raise BagEvalError(
            f'{bag} spans {(inputs.end_ns - inputs.start_ns) * 1e-9:.3f} s of inputs, less '
            f'than one step at {rate:g} Hz'
        )


def evaluate_bag(
    bag: str | Path,
    params: TerrainParams,
    out_dir: str | Path,
    *,
    rate_hz: float | None = None,
    joint_topic: str | None = None,
    odom_topic: str | None = None,
    pose_topic: str | None = None,
    progress: TextIO | None = None,
    plots: bool = True,
    force: bool = False,
    on_clock_reset: str = 'reset',
    assume_rolling: bool = False,
    params_given: Mapping[str, Any] | None = None,
) -> EvalResult:
    """
    Evaluate a bag and write every output into ``out_dir``.

    The bag is read, checked, stepped and written in one pass (see
    :func:`~terrain_soil.bag.reader.open_inputs`), so that memory does not grow with its
    length. A gap in the inputs longer than ``stale_input_timeout_s`` is skipped: nothing
    is written for it, the soil relaxes over it in one go
    (:meth:`~terrain_soil.core.model.TerrainModel.idle`) and ticking resumes on the same
    tick lattice at the next message; a note and ``skipped_gaps_s`` of summary.json say so.

    Parameters
    ----------
    bag : str or Path
        rosbag2 folder.
    params : TerrainParams
        Vehicle, soil, grid and rates.
    out_dir : str or Path
        Output folder (created), checked by :func:`check_out_dir` before anything is read.
    rate_hz : float, optional
        Step rate; ``update_rate_hz`` of the parameters when omitted [Hz].
    joint_topic, odom_topic, pose_topic : str, optional
        Input topics (see :func:`~terrain_soil.bag.reader.select_topics`); one vehicle only:
        a fleet (``vehicles.names``) is read from each vehicle's topics
        (:mod:`~terrain_soil.bag.fleet_inputs`) into outputs per vehicle (docs/bag_eval.md).
    progress : TextIO, optional
        Stream for the progress bar, drawn only when it is a terminal.
    plots : bool, default True
        Draw the PNG figures.
    force : bool, default False
        Replace a previous result of this tool in ``out_dir``.
    on_clock_reset : {'reset', 'keep'}, default 'reset'
        What input stamps that jump back do to the soil (see
        :class:`~terrain_soil.bridge.loop.LoopCore`).
    assume_rolling : bool, default False
        Derive each wheel's spin from the odometry twist as rolling without slip
        (:mod:`terrain_soil.bridge.rolling`; also on with the ``assume_rolling``
        parameter): joint states are not needed, longitudinal slip and its shear are not
        measured (zero by assumption), and the distance is the twist's speed integrated
        over time (speed * dt), not the path of the pose. summary.json says so
        (``assumed_rolling``, ``shear_measured``, ``distance_from``, a note).
    params_given : Mapping, optional
        The values the user set (the parameters file's) that ``params`` was built from.
        With them, when ``params`` has no ``vehicle.urdf_file``, a ``/robot_description``
        message recorded in the bag describes the vehicle: its URDF's values under
        these (as with a ``vehicle.urdf_file``), with a note.

    Returns
    -------
    EvalResult

    Raises
    ------
    BagEvalError
        For a bag or option that cannot be evaluated, an output folder it refuses, or
        outputs that cannot be written (the folder then holds the previous result or none).
        A bag found corrupt part-way leaves the previous result or none as well.

    """
    check_out_dir(bag, out_dir, force=force)
    rate = float(params['update_rate_hz'] if rate_hz is None else rate_hz)
    # The schema's range of update_rate_hz: a rate of 1e9 Hz would step forever.
    low, high = _RATE_RANGE_HZ
    if not (math.isfinite(rate) and low <= rate <= high):
        raise BagEvalError(
            f'--rate-hz must be between {low:g} and {high:g} Hz (the range of '
            f'update_rate_hz), got {rate_hz!r}'
        )
    # With vehicles.names, each vehicle's topics and params file (docs/bag_eval.md).
    fleet = fleet_in_bag(
        params, joint_topic=joint_topic, odom_topic=odom_topic, pose_topic=pose_topic
    )
    params, vehicle_notes = _bag_vehicle(bag, params, params_given if fleet is None else None)
    if assume_rolling and not params['assume_rolling']:
        params = params.replace({'assume_rolling': True})
    rolling = bool(params['assume_rolling'])
    choose = None if fleet is None else FleetTopics(fleet, assume_rolling=rolling)
    wall0 = time.perf_counter()
    with open_inputs(
        bag,
        joint_topic=joint_topic,
        odom_topic=odom_topic,
        pose_topic=pose_topic,
        assume_rolling=rolling,
        choose=choose,
    ) as inputs:
        inputs.notes[:0] = vehicle_notes
        if not rolling and fleet is None:
            _check_wheel_joints(inputs, params)
        elif not rolling:
            check_fleet_joints(inputs, fleet)
        if inputs.exhausted:
            _check_span(bag, inputs, 1e9 / rate, rate)
        out = Path(out_dir)
        created = _make_out_dir(out)
        stage = out / f'{_STAGE_PREFIX}{os.getpid()}'
        try:
            shutil.rmtree(stage, ignore_errors=True)
            stage.mkdir()
            result = _evaluate_into(
                stage, inputs, params, rate, progress, plots, bag, wall0, on_clock_reset, choose
            )
            _commit(stage, out)
        except OSError as err:
            raise BagEvalError(
                f'writing the outputs into {out} failed: {err.strerror or err}; it holds the '
                'previous result or none'
            ) from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)
            if created:
                with contextlib.suppress(OSError):
                    out.rmdir()  # only when empty: a failed first run leaves no folder
    result.files = [out / p.name for p in result.files]
    return result


def _bag_vehicle(
    bag: str | Path, params: TerrainParams, given: Mapping[str, Any] | None
) -> tuple[TerrainParams, list[str]]:
    """Return the parameters with the vehicle of the bag's /robot_description, and notes."""
    if given is None or params['vehicle.urdf_file']:
        return params, []
    found = read_robot_description(bag)
    if found is None:
        return params, []
    text, count = found
    source = f'{ROBOT_DESCRIPTION_TOPIC} in the bag'
    if count > 1:
        source += f' (the first of its {count} messages)'
    try:
        vehicle = params_from_description(given, text, source=source)
    except ParamError as err:
        raise BagEvalError(f'{err}; or pass --urdf FILE') from err
    return vehicle.params, vehicle.notes()


def _evaluate_into(
    stage: Path,
    inputs: BagInputs,
    params: TerrainParams,
    rate: float,
    progress: TextIO | None,
    plots: bool,
    bag: str | Path,
    wall0: float,
    on_clock_reset: str,
    fleet: FleetTopics | None = None,
) -> EvalResult:
    """Run the loop over the bag's inputs as they are read; write every output into ``stage``."""
    start_ns = inputs.start_ns
    step_ns = 1e9 / rate
    # The output bag is written in a forked child where the platform can fork.
    writer_class = (
        BackgroundBagWriter
        if 'fork' in multiprocessing.get_all_start_methods()
        else OutputBagWriter
    )
    own = None if fleet is None else fleet.vehicles
    vehicles = own and [VehicleOutputs(v.topics, tuple(v.params.wheel_names)) for v in own]
    writer = writer_class(stage / OUTPUT_BAG_NAME, params, vehicles=vehicles)
    core = LoopCore(
        params, load_topic_config(), writer.types, rate_hz=rate, on_clock_reset=on_clock_reset
    )
    take = {'joint': core.take_joint_state, 'odom': core.take_odometry, 'pose': core.take_pose}
    for lane in core.lanes:
        lane.tracker.stamps_are_receive_times = inputs.stamps_from_receive_time
    stale_timeout = params['stale_input_timeout_s']
    bar = _Progress(_n_steps(start_ns, step_ns, inputs.estimated_end_ns) + 1, progress)
    model_errors = stale_ticks = n_ticks = 0
    gaps: list[tuple[int, int]] = []
    soil_codes = core.model.grid.soil_codes
    log_options = {
        'csv_path': stage / 'wheels.csv',
        'max_rows': PLOT_ROWS,
        'terrain_codes': None if soil_codes is None else code_names(soil_codes),
        'distance_from_twist': core.tracker.assume_rolling,
    }
    fleet_log = None
    if fleet is None:
        log = ResultLog(params.wheel_names, **log_options)
    else:
        fleet_log = FleetLog([(ln.name, ln.wheel_names) for ln in core.lanes], **log_options)
        log = fleet_log.log
    try:
        writer.write_layout(start_ns)
        plan = _plan_ticks(inputs.messages(), start_ns, step_ns, stale_timeout * 1e9)
        for k, now_ns, batch, skipped_ns, gap_from_ns in plan:
            if skipped_ns:
                core.model.idle(skipped_ns * 1e-9)
                core.skip_to(_lattice_ns(start_ns, step_ns, k - 1))
                gaps.append((skipped_ns, gap_from_ns))
            # Every message received up to this tick is taken first, as the node's executor would.
            for item in batch:
                take[item.kind](item.msg, item.stamp_s, item.log_time_ns, item.vehicle)
            tick = core.tick(now_ns)
            n_ticks += 1
            model_errors += tick.status is TickStatus.MODEL_ERROR
            stale_ticks += tick.status is TickStatus.STALE
            if fleet_log is not None:
                record_fleet_tick(fleet_log, writer, core, tick, (now_ns - start_ns) * 1e-9)
            else:
                log.add(
                    (now_ns - start_ns) * 1e-9,
                    tick.result,
                    core.tracker.vehicle_pose(),
                    tick.status is TickStatus.STALE,
                    speed_m_s=core.tracker.body_speed_m_s(),
                )
                writer.write_step(now_ns, tick.result, wrench_wheels=tick.wrench_wheels)
            if tick.soil_map is not None:
                writer.write_map(now_ns, tick.soil_map)
            bar.update(k + 1)
        _check_span(bag, inputs, step_ns, rate)
        writer.close()
        log.close()
    except BaseException:
        writer.abort()
        log.close()
        core.close()
        raise
    finally:
        bar.close()
    wall_loop = time.perf_counter() - wall0
    tracker, model = core.tracker, core.model
    duration_s = (inputs.end_ns - start_ns) * 1e-9
    skipped_s = sum(g for g, _ in gaps) * 1e-9
    selections = {'': inputs.selection} if fleet is None else fleet.selections
    if core.soil_model.spill_note:
        inputs.notes.append(core.soil_model.spill_note)
    inputs.notes += run_notes(
        core,
        {name: s.joint_topic for name, s in selections.items()},
        start_ns=start_ns,
        gaps=gaps,
        all_stale=stale_ticks == n_ticks,
        stale_timeout_s=stale_timeout,
    )
    trackers = [lane.tracker for lane in core.lanes]
    topics = fleet_topics_summary(selections)
    extra = {
        'bag': Path(bag).name,
        'storage': inputs.storage,
        'topics': topics[''] if fleet is None else topics,
        'integrated_twist': any(t.integrating_twist for t in trackers),
        'assumed_rolling': bool(tracker.assume_rolling),
        'shear_measured': not tracker.assume_rolling,
        'distance_from': 'twist' if tracker.assume_rolling else 'pose',
        'stamps_from_receive_time': inputs.stamps_from_receive_time,
        'ignored_joints': sorted(set().union(*(t.ignored_joints for t in trackers))),
        'model_resets': core.input_resets,
        'model_errors': model_errors,
        'skipped_gaps_s': skipped_s,
        # The soil in memory: the tiles within grid.resident_radius_m of the vehicles at the
        # end; those farther were spilled to disk (counts in grid_tiles).
        'grid_memory_bytes': int(model.grid.memory_bytes),
        'grid_tiles': {'resident': int(model.grid.n_tiles), **spill_counts(model.grid)},
        'notes': inputs.notes,
        'tool': TOOL,
    }
    options = {'duration_s': duration_s, 'rate_hz': rate, 'rejections': merged_counts(core)}
    if fleet_log is None:
        summary = summarize(log, **options, extra=extra)
    else:
        summary = fleet_log.summarize(**options, extra=extra)
    files = write_outputs(stage, log, summary, model if plots else None, title=Path(bag).name)
    files.insert(0, stage / OUTPUT_BAG_NAME)
    core.close()
    return EvalResult(log, summary, files, wall_loop, n_ticks, duration_s)
