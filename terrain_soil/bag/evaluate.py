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
- ``wheels.csv``: one row per wheel per step;
- ``summary.json``: distance, duration, energy per wheel and mechanism, power,
  sinkage, slide-out margin and the input rejections;
- ``sinkage.png``, ``power.png``, ``energy.png``, ``rut_map.png``
  (:mod:`terrain_soil.report`).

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

import contextlib
from dataclasses import dataclass
import json
import math
import multiprocessing
import os
from pathlib import Path
import shutil
import time
from typing import Any, TextIO

from terrain_soil.bag.errors import BagEvalError
from terrain_soil.bag.reader import BagInputs, read_inputs
from terrain_soil.bag.writer import BackgroundBagWriter, OUTPUT_BAG_NAME, OutputBagWriter
from terrain_soil.bridge.loop import LoopCore, TickStatus
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.core.params import SCHEMA, TerrainParams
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
    """Refuse a bag whose JointState names none of the parameters' wheel spin joints."""
    seen: dict[str, None] = {}
    for item in inputs.messages:
        if item.kind == 'joint':
            seen.update(dict.fromkeys(item.msg.name))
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
) -> EvalResult:
    """
    Evaluate a bag and write every output into ``out_dir``.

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
        Input topics (see :func:`~terrain_soil.bag.reader.select_topics`).
    progress : TextIO, optional
        Stream for the progress bar, drawn only when it is a terminal.
    plots : bool, default True
        Draw the PNG figures.
    force : bool, default False
        Replace a previous result of this tool in ``out_dir``.
    on_clock_reset : {'reset', 'keep'}, default 'reset'
        What input stamps that jump back do to the soil (see
        :class:`~terrain_soil.bridge.loop.LoopCore`).

    Returns
    -------
    EvalResult

    Raises
    ------
    BagEvalError
        For a bag or option that cannot be evaluated, an output folder it refuses, or
        outputs that cannot be written (the folder then holds the previous result or none).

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
    wall0 = time.perf_counter()
    inputs = read_inputs(
        bag, joint_topic=joint_topic, odom_topic=odom_topic, pose_topic=pose_topic
    )
    _check_wheel_joints(inputs, params)
    start_ns, end_ns = inputs.start_ns, inputs.end_ns
    step_ns = 1e9 / rate
    # Ticks at the first message and every step after it, as the node ticks on the bag's clock.
    n_steps = int((end_ns - start_ns) // step_ns)
    if n_steps == 0:
        raise BagEvalError(
            f'{bag} spans {(end_ns - start_ns) * 1e-9:.3f} s of inputs, less than one '
            f'step at {rate:g} Hz'
        )
    n_ticks = n_steps + 1
    out = Path(out_dir)
    created = _make_out_dir(out)
    stage = out / f'{_STAGE_PREFIX}{os.getpid()}'
    try:
        shutil.rmtree(stage, ignore_errors=True)
        stage.mkdir()
        result = _evaluate_into(
            stage, inputs, params, rate, n_ticks, progress, plots, bag, wall0, on_clock_reset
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


def _evaluate_into(
    stage: Path,
    inputs: BagInputs,
    params: TerrainParams,
    rate: float,
    n_ticks: int,
    progress: TextIO | None,
    plots: bool,
    bag: str | Path,
    wall0: float,
    on_clock_reset: str,
) -> EvalResult:
    """Run the loop over the bag's inputs and write every output into ``stage``."""
    start_ns, end_ns = inputs.start_ns, inputs.end_ns
    step_ns = 1e9 / rate
    log = ResultLog(params.wheel_names)
    # The output bag is written in a forked child where the platform can fork.
    writer_class = (
        BackgroundBagWriter
        if 'fork' in multiprocessing.get_all_start_methods()
        else OutputBagWriter
    )
    writer = writer_class(stage / OUTPUT_BAG_NAME, params)
    core = LoopCore(
        params, load_topic_config(), writer.types, rate_hz=rate, on_clock_reset=on_clock_reset
    )
    take = {'joint': core.take_joint_state, 'odom': core.take_odometry, 'pose': core.take_pose}
    core.tracker.stamps_are_receive_times = inputs.stamps_from_receive_time
    stale_timeout = params['stale_input_timeout_s']
    bar = _Progress(n_ticks, progress)
    model_errors = 0
    try:
        writer.write_layout(start_ns)
        k_msg = 0
        messages = inputs.messages
        for k in range(n_ticks):
            now_ns = start_ns + int(round(k * step_ns))
            # Every message received up to this tick is taken first, as the node's executor would.
            while k_msg < len(messages) and messages[k_msg].log_time_ns <= now_ns:
                item = messages[k_msg]
                take[item.kind](item.msg, item.stamp_s)
                k_msg += 1
            tick = core.tick(now_ns)
            model_errors += tick.status is TickStatus.MODEL_ERROR
            log.add(
                (now_ns - start_ns) * 1e-9,
                tick.result,
                core.tracker.vehicle_pose(),
                tick.status is TickStatus.STALE,
            )
            writer.write_step(now_ns, tick.result, wrench_wheels=tick.wrench_wheels)
            if tick.soil_map is not None:
                writer.write_map(now_ns, tick.soil_map)
            bar.update(k + 1)
        writer.close()
    except BaseException:
        writer.abort()
        raise
    finally:
        bar.close()
    wall_loop = time.perf_counter() - wall0
    tracker, model = core.tracker, core.model
    duration_s = (end_ns - start_ns) * 1e-9
    if tracker.ignored_joints:
        ignored = ', '.join(sorted(tracker.ignored_joints))
        inputs.notes.append(f'joint states: ignored non-wheel joints {ignored}')
    if tracker.integrating_twist:
        inputs.notes.append('odometry: pose is zero or frozen; integrated the twist')
    if core.input_reset_log:
        inputs.notes.append(core.input_reset_note(start_ns))
    if all(log.stale):
        cause = (
            'joint states have no velocity for the wheel joints'
            if tracker.counts.get('missing_velocity') and tracker.missing_wheels()
            else "check the bag's stamps"
        )
        inputs.notes.append(
            f'every step had stale or missing inputs (older than {stale_timeout:g} s): '
            f'zero forces throughout; {cause}'
        )
    if tracker.counts:
        counted = ', '.join(f'{kind} {n}' for kind, n in sorted(tracker.counts.items()))
        inputs.notes.append(f'input rejections: {counted}')
    missing = tracker.missing_wheels()
    if missing:
        inputs.notes.append(f'joint states: no spin joint seen for {", ".join(missing)}')
    extra = {
        'bag': Path(bag).name,
        'storage': inputs.storage,
        'topics': {
            'joint_states': inputs.selection.joint_topic,
            'odometry': inputs.selection.odom_topic,
            'pose': inputs.selection.pose_topic,
        },
        'integrated_twist': bool(tracker.integrating_twist),
        'stamps_from_receive_time': inputs.stamps_from_receive_time,
        'ignored_joints': sorted(tracker.ignored_joints),
        'model_resets': core.input_resets,
        'model_errors': model_errors,
        'notes': inputs.notes,
        'tool': TOOL,
    }
    summary = summarize(
        log, duration_s=duration_s, rate_hz=rate, rejections=tracker.counts, extra=extra
    )
    files = write_outputs(stage, log, summary, model if plots else None, title=Path(bag).name)
    files.insert(0, stage / OUTPUT_BAG_NAME)
    return EvalResult(log, summary, files, wall_loop, n_ticks, duration_s)
