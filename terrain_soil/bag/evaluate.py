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
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import multiprocessing
from pathlib import Path
import time
from typing import Any, TextIO

from terrain_soil.bag.errors import BagEvalError
from terrain_soil.bag.reader import BagInputs, read_inputs
from terrain_soil.bag.writer import BackgroundBagWriter, OUTPUT_BAG_NAME, OutputBagWriter
from terrain_soil.bridge.loop import LoopCore, TickStatus
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.core.params import TerrainParams
from terrain_soil.report.log import ResultLog
from terrain_soil.report.outputs import write_outputs
from terrain_soil.report.summary import summarize

__all__ = ['EvalResult', 'evaluate_bag']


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
        Output folder (created).
    rate_hz : float, optional
        Step rate; ``update_rate_hz`` of the parameters when omitted [Hz].
    joint_topic, odom_topic, pose_topic : str, optional
        Input topics (see :func:`~terrain_soil.bag.reader.select_topics`).
    progress : TextIO, optional
        Stream for the progress bar, drawn only when it is a terminal.
    plots : bool, default True
        Draw the PNG figures.

    Returns
    -------
    EvalResult

    Raises
    ------
    BagEvalError
        For a bag or option that cannot be evaluated.

    """
    rate = float(params['update_rate_hz'] if rate_hz is None else rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise BagEvalError(f'--rate-hz must be a positive number, got {rate_hz!r}')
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
    out.mkdir(parents=True, exist_ok=True)
    log = ResultLog(params.wheel_names)
    # The output bag is written in a forked child where the platform can fork.
    writer_class = (
        BackgroundBagWriter
        if 'fork' in multiprocessing.get_all_start_methods()
        else OutputBagWriter
    )
    writer = writer_class(out / OUTPUT_BAG_NAME, params)
    core = LoopCore(params, load_topic_config(), writer.types, rate_hz=rate)
    take = {'joint': core.take_joint_state, 'odom': core.take_odometry, 'pose': core.take_pose}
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
    if all(log.stale):
        inputs.notes.append(
            f'every step had stale or missing inputs (older than {stale_timeout:g} s): '
            "zero forces throughout; check the bag's stamps"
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
    }
    summary = summarize(
        log, duration_s=duration_s, rate_hz=rate, rejections=tracker.counts, extra=extra
    )
    files = write_outputs(out, log, summary, model if plots else None, title=Path(bag).name)
    files.insert(0, out / OUTPUT_BAG_NAME)
    return EvalResult(log, summary, files, wall_loop, n_ticks, duration_s)
