"""
Benchmark of a long drive out and back in the evaluator: memory against distance.

Writes an input bag of the Stryker driving ``--km`` kilometres straight out at
``--speed-m-s`` and back on the same track after turning on the spot (JointState and Odometry at
``--input-hz``), then runs the evaluator on it (``evaluate_bag``, in this process)
at ``--rate-hz`` with the parameters' ``grid.resident_radius_m`` (or
``--resident-radius-m``; 0 keeps every tile in memory). While it runs, a thread
samples this process's RSS; the evaluator's progress gives the distance driven at each
sample. It prints RSS against distance, the step time (the evaluator's mean), and the
outbound and return compaction energy per metre (the return leg rolls in the outbound
ruts, so it is lower).

Run: ``python benchmarks/long_drive_eval.py [--km 10] [--speed-m-s 10] [--rate-hz 100]
[--resident-radius-m 100] [--keep DIR]``. Prints figures only.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
import shutil
import sys
import tempfile
import threading
import time
from types import SimpleNamespace

import numpy as np
from terrain_soil.bag.evaluate import evaluate_bag
from terrain_soil.bag.writer import write_input_bag
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.results import WHEEL_FIELDS

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'stryker_cl.yaml'
PAGE_BYTES = os.sysconf('SC_PAGE_SIZE')
#: Yaw rate of the turn on the spot at the far end [rad/s].
PIVOT_RATE_RAD_S = 0.5


def rss_bytes() -> int:
    """Resident set size of this process, from /proc/self/statm [B]."""
    with open('/proc/self/statm') as statm:
        return int(statm.read().split()[1]) * PAGE_BYTES


def drive_samples(params: TerrainParams, km: float, speed_m_s: float, input_hz: float):
    """Yield the samples of the drive: out along +x, a turn on the spot, back along -x."""
    leg_s = km * 1e3 / speed_m_s
    turn_s = math.pi / PIVOT_RATE_RAD_S
    dt = 1.0 / input_hz
    radius = params.rolling_radius_m
    wheel_y = np.asarray(params.wheel_y_m)
    n = int((2 * leg_s + turn_s) / dt) + 1
    leg_m = km * 1e3
    angle = np.zeros(len(wheel_y))
    for k in range(n):
        t = k * dt
        if t < leg_s:
            x, yaw, v, rate = speed_m_s * t, 0.0, speed_m_s, 0.0
        elif t < leg_s + turn_s:
            # Turning on the spot at the far end, so that the way back is the same track.
            x, yaw, v, rate = leg_m, PIVOT_RATE_RAD_S * (t - leg_s), 0.0, PIVOT_RATE_RAD_S
        else:
            x, yaw, v, rate = leg_m - speed_m_s * (t - leg_s - turn_s), math.pi, speed_m_s, 0.0
        spin = (v - rate * wheel_y) / radius * (1.05 if v > 0.0 else 1.0)
        angle = angle + spin * dt
        yield SimpleNamespace(
            time_s=100.0 + t, x_m=x, y_m=0.0, yaw_rad=yaw, vx_m_s=v, vy_m_s=0.0,
            yaw_rate_rad_s=rate, spin_rad_s=spin, wheel_angle_rad=angle, drive_force_n=0.0,
            steer_rad=None,
        )


class Progress:
    """A fake terminal for the evaluator's progress bar: keeps (wall time, steps done)."""

    def __init__(self) -> None:
        self.marks: list[tuple[float, int]] = []

    def isatty(self) -> bool:
        """Pretend to be a terminal, so that the bar is drawn."""
        return True

    def write(self, text: str) -> None:
        """Take the steps done from one redraw of the bar."""
        if '/' in text and 'steps' in text:
            done = int(text.rsplit(' ', 2)[-2].split('/')[0])
            self.marks.append((time.perf_counter(), done))

    def flush(self) -> None:
        """Do nothing."""


def main(argv: list[str] | None = None) -> int:
    """Write the bag, evaluate it, print RSS against distance and the energies."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--km', type=float, default=10.0, help='length of each leg [km]')
    parser.add_argument('--speed-m-s', type=float, default=10.0, help='vehicle speed [m/s]')
    parser.add_argument('--rate-hz', type=float, default=100.0, help='evaluator step rate [Hz]')
    parser.add_argument('--input-hz', type=float, default=50.0, help='input message rate [Hz]')
    parser.add_argument(
        '--resident-radius-m', type=float, default=None,
        help="grid.resident_radius_m (default the parameters'); 0 keeps every tile",
    )
    parser.add_argument('--report-every-km', type=float, default=1.0)
    parser.add_argument('--keep', type=Path, default=None, help='keep the bag and outputs here')
    args = parser.parse_args(argv)
    params = TerrainParams.from_yaml(CONFIG)
    if args.resident_radius_m is not None:
        params = params.replace({'grid.resident_radius_m': args.resident_radius_m})
    work = Path(tempfile.mkdtemp(prefix='terrain_soil_long_drive_'))
    folder = args.keep or work
    bag = folder / 'drive_bag'
    try:
        t0 = time.perf_counter()
        write_input_bag(bag, drive_samples(params, args.km, args.speed_m_s, args.input_hz), params)
        print(
            f'Long drive in the evaluator: Stryker, {args.km:g} km out and back at '
            f'{args.speed_m_s:g} m/s, {args.rate_hz:g} Hz, grid '
            f'{params["grid.resolution_m"] * 100:g} cm, resident radius '
            f'{params["grid.resident_radius_m"]:g} m (bag written in '
            f'{time.perf_counter() - t0:.0f} s)', flush=True,
        )
        samples: list[tuple[float, int]] = []
        stop = threading.Event()

        def sample() -> None:
            while not stop.wait(0.5):
                samples.append((time.perf_counter(), rss_bytes()))

        sampler = threading.Thread(target=sample, daemon=True)
        progress = Progress()
        sampler.start()
        start = time.perf_counter()
        result = evaluate_bag(
            bag, params, folder / 'eval', rate_hz=args.rate_hz, progress=progress, plots=False
        )
        wall_s = time.perf_counter() - start
        stop.set()
        sampler.join()
        report(args, progress, samples, result, wall_s)
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


def report(args, progress: Progress, samples, result, wall_s: float) -> None:
    """Print RSS against distance, and the outbound and return compaction per metre."""
    marks = np.array(progress.marks, dtype=float).reshape(-1, 2)
    step_m = args.speed_m_s / args.rate_hz
    print('| distance | RSS |\n|---|---|')
    next_km = 0.0
    for t, rss in samples:
        if len(marks) == 0:
            break
        done = float(np.interp(t, marks[:, 0], marks[:, 1]))
        km = done * step_m / 1e3
        if km + 1e-9 >= next_km:
            print(f'| {km:.1f} km | {rss / 2**20:.0f} MiB |', flush=True)
            next_km += args.report_every_km
    s = result.summary
    log = result.log.arrays()
    t_s = log['time_s']
    power_w = log['table'][:, :, WHEEL_FIELDS.index('power_compaction_w')].sum(axis=1)
    # The kept rows (thinned on a long run) integrated over time, split at the U-turn.
    mid = t_s[0] + 0.5 * (t_s[-1] - t_s[0])
    out = t_s <= mid
    out_j = float(np.trapezoid(power_w[out], t_s[out]))
    back_j = float(np.trapezoid(power_w[~out], t_s[~out]))
    leg_m = args.km * 1e3
    print(
        f'\n{s["steps"]} steps in {wall_s:.0f} s ({1e3 * wall_s / max(s["steps"], 1):.2f} ms a '
        f'step: reading, stepping, writing); grid at the end: '
        f'{s["grid_memory_bytes"] / 2**20:.0f} MiB, tiles {s.get("grid_tiles")}'
    )
    print(
        f'compaction: outbound half {out_j / leg_m:.1f} J/m, return half {back_j / leg_m:.1f} '
        f'J/m (return / outbound {back_j / out_j:.3f})'
    )


if __name__ == '__main__':
    sys.exit(main())
