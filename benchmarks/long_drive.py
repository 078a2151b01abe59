"""
Benchmark of a long straight drive out and back on the same track: memory and stalls.

Drives a Stryker (``config/stryker_cl.yaml``; wheel states built as
``benchmarks/model_step.py`` builds them, on a straight line at UTM-sized
coordinates) ``--km`` kilometres out at ``--speed-m-s`` and back on the same track
(a U-turn: heading pi, so the wheels run in the outbound ruts), one
``TerrainModel.step`` per tick at ``--rate-hz``. Every ``--report-every-m`` metres
it prints the distance, the process RSS (``/proc/self/statm``), the resident tiles,
the step's median / p99 / max wall time and its CPU time (``time.thread_time``) over
the last segment, and with spilling the CPU time of the residency's ``maintain``
calls inside the steps (and how many took over 0.3 ms); at the end the outbound
and return compaction energy per metre and mean compaction power (the return leg
sees the outbound ruts, so its figures are lower), and the step times of the whole
drive: median, p99, their ratio, the steps over 5 ms, the first step and the slowest.

The model spills as the package does (``grid.resident_radius_m``, default 100 m, and
``grid.spill_dir``): tiles farther than the radius from every wheel go to a
:class:`~terrain_soil.core.tile_store.TileStore` and come back ahead of the vehicle
(:class:`~terrain_soil.core.residency.Residency`, inside ``TerrainModel.step``, so the
step times include it); ``--resident-radius-m 0`` keeps every tile in memory. With
``--attribute`` every step also records what it did besides the physics (new tiles,
a rebuilt tile table, a pool growth, page faults, garbage collections) and the end
prints which of these the slowest steps did. With ``--stacks`` a thread samples the
stepping thread's Python stack every 0.3 ms while a step runs over 2.5 ms, and the end
prints, for each step over 4 ms, its most frequent stacks (a frame of the model that
calls a compiled kernel is the innermost one while the kernel runs).

With ``--tile-costs`` it only prints the CPU time of the grid's tile operations
and of a step right after a tile was released.

Run: ``python benchmarks/long_drive.py [--km 1] [--speed-m-s 3] [--rate-hz 500]
[--resident-radius-m 100] [--spill-dir DIR] [--attribute] [--stacks] [--tile-costs]``.
Prints figures only: it asserts no timing.
"""

from __future__ import annotations

import argparse
import collections
import gc
import math
import os
from pathlib import Path
import resource
import sys
import threading
import time
import traceback

import numpy as np
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.vehicle import wheel_states_from_vehicle

X0_M = 4.0e5
Y0_M = 3.0e6
CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'stryker_cl.yaml'
TILE_API = ('export_tile', 'release_tile', 'restore_tile', 'allocated_keys')
PAGE_BYTES = os.sysconf('SC_PAGE_SIZE')


def rss_bytes() -> int:
    """Resident set size of this process, from /proc/self/statm [B]."""
    with open('/proc/self/statm') as statm:
        return int(statm.read().split()[1]) * PAGE_BYTES


def resident_tiles(grid) -> int:
    """Return the number of tiles the grid holds in memory."""
    if hasattr(grid, 'allocated_keys'):
        return len(grid.allocated_keys())
    return grid.n_tiles


class GcWatch:
    """Count the garbage collections that ran (``gc.callbacks``)."""

    def __init__(self) -> None:
        self.count = 0
        gc.callbacks.append(self._callback)

    def _callback(self, phase: str, info: dict) -> None:
        if phase == 'start':
            self.count += 1


class Drive:
    """One drive's per-step records and its printing."""

    def __init__(self, model: TerrainModel, args, residency=None) -> None:
        self.model = model
        self.args = args
        self.residency = residency
        self.dt_s = 1.0 / args.rate_hz
        p = model.params
        self.spin = np.full(len(p.wheel_names), args.speed_m_s * 1.05 / model.rolling_radius_m)
        self.odometer_m = 0.0
        self.segment: list[tuple[float, ...]] = []
        self.slow: list[tuple[float, ...]] = []
        self.all_steps: list[np.ndarray] = []
        self.gc = GcWatch()
        self.sampler = StackSampler() if args.stacks else None
        self.next_report_m = args.report_every_m
        # CPU time of each step and of each maintain call inside it (thread_time) [s].
        self.step_cpu_s: list[float] = []
        self.maintain_cpu_s: list[float] = []
        if residency is not None:
            maintain = residency.maintain

            def timed(*a, **kw):
                start = time.thread_time()
                try:
                    return maintain(*a, **kw)
                finally:
                    self.maintain_cpu_s.append(time.thread_time() - start)

            residency.maintain = timed

    def leg(self, x_start_m: float, direction: float, distance_m: float) -> tuple[float, float]:
        """Drive one leg; return its compaction energy [J] and duration [s]."""
        args, model, p = self.args, self.model, self.model.params
        speed, dt = args.speed_m_s, self.dt_s
        yaw = 0.0 if direction > 0 else math.pi
        steps = int(round(distance_m / (speed * dt)))
        grid = model.grid
        energy_j = 0.0
        for i in range(steps):
            x_m = x_start_m + direction * speed * dt * i
            wheels = wheel_states_from_vehicle(
                p, x_m=x_m, y_m=Y0_M, yaw_rad=yaw, vx_m_s=speed, vy_m_s=0.0,
                yaw_rate_rad_s=0.0, spin_rad_s=self.spin,
            )
            if args.attribute:
                tiles0, gen0 = grid.n_tiles, getattr(grid, 'generation', 0)
                table0, gc0 = getattr(grid, '_table_key', None), self.gc.count
                flt0 = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
                cpu0 = time.thread_time()
            if self.sampler is not None:
                self.sampler.begin()
            start, cpu_start = time.perf_counter(), time.thread_time()
            result = model.step(dt, wheels)
            step_s = time.perf_counter() - start
            if self.sampler is not None:
                self.sampler.end(step_s)
            self.step_cpu_s.append(time.thread_time() - cpu_start)
            if args.attribute:
                cpu_s = time.thread_time() - cpu0
                flt = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - flt0
                record = (
                    step_s, grid.n_tiles - tiles0, getattr(grid, 'generation', 0) != gen0,
                    getattr(grid, '_table_key', None) is not table0, flt, self.gc.count - gc0,
                    cpu_s,
                )
            else:
                record = (step_s,)
            self.segment.append(record)
            energy_j += float(result.power_compaction_w.sum()) * dt
            self.odometer_m += speed * dt
            if self.odometer_m >= self.next_report_m - 1e-9:
                self.report()
                self.next_report_m += args.report_every_m
        return energy_j, steps * dt

    def report(self) -> None:
        """Print the row of the segment that just ended."""
        rows = np.array(self.segment)
        self.all_steps.append(rows)
        self.segment = []
        step_ms = rows[:, 0] * 1e3
        line = (
            f'| {self.odometer_m / 1e3:.2f} km | {rss_bytes() / 2**20:.0f} MiB | '
            f'{resident_tiles(self.model.grid)} | {np.median(step_ms):.3f} | '
            f'{np.percentile(step_ms, 99):.3f} | {step_ms.max():.1f} | {step_ms.mean():.3f} |'
        )
        cpu_ms = np.array(self.step_cpu_s) * 1e3
        self.step_cpu_s = []
        line += (
            f' {np.median(cpu_ms):.3f} / {np.percentile(cpu_ms, 99):.3f} / {cpu_ms.max():.2f} |'
        )
        if self.residency is not None:
            line += f' {len(self.residency.store)} |'
            ms = np.array(self.maintain_cpu_s or [0.0]) * 1e3
            self.maintain_cpu_s = []
            line += (
                f' {np.median(ms):.3f} / {np.percentile(ms, 99):.3f} / {ms.max():.2f} | '
                f'{int(np.sum(ms > 0.3))} |'
            )
        print(line, flush=True)

    def overall(self) -> None:
        """Print the step times of the whole drive: median, p99 (and its ratio), the slowest."""
        ms = np.concatenate(self.all_steps)[:, 0] * 1e3
        median, p99 = np.median(ms), np.percentile(ms, 99)
        slowest = np.sort(ms)[::-1][:5]
        print(
            f'all {len(ms)} steps: median {median:.3f} ms, p99 {p99:.3f} ms (p99 / median '
            f'{p99 / median:.2f}), over 5 ms: {int(np.sum(ms > 5.0))}, first step '
            f'{ms[0]:.2f} ms, slowest {", ".join(f"{v:.1f}" for v in slowest)} ms'
        )

    def attribution(self) -> None:
        """Print what the slowest steps did besides the physics."""
        rows = np.concatenate(self.all_steps)
        ms = rows[:, 0] * 1e3
        p99 = np.percentile(ms, 99)
        median = np.median(ms)
        groups = {
            'all steps': np.ones(len(ms), bool),
            f'steps > p99 ({p99:.2f} ms)': ms > p99,
            f'steps > 3 x median ({3 * median:.2f} ms)': ms > 3 * median,
            'steps > 5 ms': ms > 5.0,
        }
        print('\nWhat the steps did (per group: share of steps that ...)')
        print('| group | steps | mean ms | mean CPU ms | waited > 1 ms (wall - CPU) | new tile '
              '| tile table rebuilt | generation bumped | page faults (mean) | gc ran |')
        print('|' + '---|' * 10)
        for name, sel in groups.items():
            n = int(sel.sum())
            if n == 0:
                print(f'| {name} | 0 |' + ' |' * 8)
                continue
            r = rows[sel]
            print(
                f'| {name} | {n} | {ms[sel].mean():.2f} | {r[:, 6].mean() * 1e3:.2f} | '
                f'{np.mean(r[:, 0] - r[:, 6] > 1e-3) * 100:.1f} % | '
                f'{np.mean(r[:, 1] > 0) * 100:.1f} % | '
                f'{np.mean(r[:, 3] > 0) * 100:.1f} % | {np.mean(r[:, 2] > 0) * 100:.2f} % | '
                f'{r[:, 4].mean():.1f} | {np.mean(r[:, 5] > 0) * 100:.1f} % |'
            )
        table = rows[:, 3] > 0
        new_tile = rows[:, 1] > 0
        for name, sel in (
            ('table rebuilt, no new tile', table & ~new_tile),
            ('new tile(s)', new_tile),
            ('neither', ~table & ~new_tile),
        ):
            if sel.any():
                print(
                    f'{name}: {int(sel.sum())} steps, median {np.median(ms[sel]):.2f} ms, '
                    f'p99 {np.percentile(ms[sel], 99):.2f} ms, max {ms[sel].max():.1f} ms'
                )
        worst = np.argsort(ms)[-5:][::-1]
        print('slowest steps (ms, CPU ms, new tiles, generation bumped, page faults, gc):', [
            (round(float(ms[i]), 1), round(float(rows[i, 6]) * 1e3, 1), int(rows[i, 1]),
             bool(rows[i, 2]), int(rows[i, 4]), int(rows[i, 5])) for i in worst
        ])
        cpu_ms = rows[:, 6] * 1e3
        print(
            f'CPU time of the step: median {np.median(cpu_ms):.3f} ms, p99 '
            f'{np.percentile(cpu_ms, 99):.3f} ms, max {cpu_ms.max():.1f} ms (wall: median '
            f'{median:.3f}, p99 {p99:.3f}, max {ms.max():.1f} ms)'
        )


class StackSampler:
    """Samples the stack of the thread that steps while a step runs long (``--stacks``)."""

    #: A step is sampled once it has run this long [s].
    SAMPLE_AFTER_S = 0.0025
    #: Steps at least this long are printed [s].
    PRINT_OVER_S = 0.004
    INTERVAL_S = 0.0003

    def __init__(self) -> None:
        self._thread_id = threading.get_ident()
        self._started_s: float | None = None
        self._step = 0
        self._stacks: dict[int, list[str]] = collections.defaultdict(list)
        self.slow: list[tuple[int, float]] = []
        threading.Thread(target=self._run, name='stack-sampler', daemon=True).start()

    def begin(self) -> None:
        """Mark the start of a step."""
        self._step += 1
        self._started_s = time.perf_counter()

    def end(self, step_s: float) -> None:
        """Mark the end of a step of ``step_s`` seconds."""
        self._started_s = None
        if step_s >= self.PRINT_OVER_S:
            self.slow.append((self._step, step_s))
        else:
            self._stacks.pop(self._step, None)

    def _run(self) -> None:
        while True:
            time.sleep(self.INTERVAL_S)
            started_s, step = self._started_s, self._step
            if started_s is None or time.perf_counter() - started_s < self.SAMPLE_AFTER_S:
                continue
            frame = sys._current_frames().get(self._thread_id)
            if frame is not None:
                stack = traceback.extract_stack(frame)[-6:]
                self._stacks[step].append(' > '.join(f'{f.name}:{f.lineno}' for f in stack))

    def report(self) -> None:
        """Print the most frequent stacks of each step over 4 ms."""
        print(f'\nStacks of the {len(self.slow)} steps over 4 ms (samples every 0.3 ms after '
              '2.5 ms; innermost frame last)')
        for step, step_s in self.slow:
            samples = self._stacks.get(step, [])
            print(f'step {step}: {step_s * 1e3:.1f} ms, {len(samples)} samples')
            for stack, n in collections.Counter(samples).most_common(3):
                print(f'  {n} x {stack}')


def require_tile_api(grid, option: str) -> None:
    """Exit with status 2 and one line when the grid lacks the tile API ``option`` needs."""
    missing = [name for name in TILE_API if not hasattr(grid, name)]
    if missing:
        print(
            f'long_drive: the soil grid has no tile API yet ({", ".join(missing)}); '
            f'run without {option}',
            file=sys.stderr,
        )
        sys.exit(2)


def tile_costs(model: TerrainModel, args, pairs: int = 200) -> None:
    """
    Print the CPU cost of the grid's tile operations, and of a step after a release.

    Drives 500 steps, then alternates a step, a ``release_tile`` of a far tile and a
    step (the second rebuilds the tile tables the release dropped); then times
    ``tile_slot`` of new tiles, ``export_tile``, ``release_tile`` and ``restore_tile``.
    """
    p, grid, dt = model.params, model.grid, 1.0 / args.rate_hz
    spin = np.full(len(p.wheel_names), args.speed_m_s * 1.05 / model.rolling_radius_m)

    def step(i: int) -> float:
        wheels = wheel_states_from_vehicle(
            p, x_m=X0_M + args.speed_m_s * dt * i, y_m=Y0_M, yaw_rad=0.0,
            vx_m_s=args.speed_m_s, vy_m_s=0.0, yaw_rate_rad_s=0.0, spin_rad_s=spin,
        )
        start = time.thread_time()
        model.step(dt, wheels)
        return time.thread_time() - start

    for i in range(500):
        step(i)
    far = [(10**6 + k, 0) for k in range(pairs)]
    for key in far:
        grid.tile_slot(*key)
    plain, after = [], []
    for k in range(pairs):
        plain.append(step(500 + 2 * k))
        grid.release_tile(far[k])
        after.append(step(501 + 2 * k))
    costs: dict[str, list[float]] = {n: [] for n in ('new', 'export', 'release', 'restore')}
    keys = [(2 * 10**6 + k, 0) for k in range(pairs)]
    for key in keys:
        start = time.thread_time()
        grid.tile_slot(*key)
        costs['new'].append(time.thread_time() - start)
    for key in keys:
        start = time.thread_time()
        arrays = grid.export_tile(key)
        costs['export'].append(time.thread_time() - start)
        start = time.thread_time()
        grid.release_tile(key)
        costs['release'].append(time.thread_time() - start)
        start = time.thread_time()
        grid.restore_tile(key, arrays)
        costs['restore'].append(time.thread_time() - start)

    def line(name: str, values: list[float]) -> None:
        ms = np.array(values) * 1e3
        print(f'| {name} | {np.median(ms):.3f} | {np.percentile(ms, 99):.3f} | {ms.max():.3f} |')

    print(f'\nCPU time of tile operations ({pairs} each), ms')
    print('| operation | median | p99 | max |')
    print('|---|---|---|---|')
    line('step', plain)
    line('step right after a release_tile', after)
    line('tile_slot of a new tile', costs['new'])
    line('export_tile', costs['export'])
    line('release_tile', costs['release'])
    line('restore_tile', costs['restore'])


def main(argv: list[str] | None = None) -> int:
    """Run the drive and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--km', type=float, default=1.0, help='length of each leg [km]')
    parser.add_argument('--speed-m-s', type=float, default=3.0, help='vehicle speed [m/s]')
    parser.add_argument('--rate-hz', type=float, default=500.0, help='steps per second [Hz]')
    parser.add_argument('--resolution-m', type=float, default=0.05, help='grid resolution [m]')
    parser.add_argument(
        '--report-every-m', type=float, default=500.0, help='distance between rows [m]'
    )
    parser.add_argument(
        '--spill-dir', default='', help="grid.spill_dir ('': the system's temporary folder)"
    )
    parser.add_argument(
        '--resident-radius-m', type=float, default=100.0,
        help='grid.resident_radius_m: tiles beyond this from every wheel are spilled; 0 keeps '
        'every tile in memory [m]',
    )
    parser.add_argument(
        '--attribute', action='store_true',
        help='record what each step did (tiles, table, faults, gc) and print it at the end',
    )
    parser.add_argument(
        '--stacks', action='store_true',
        help='sample the stack of steps over 2.5 ms and print those of the steps over 4 ms',
    )
    parser.add_argument(
        '--tile-costs', action='store_true',
        help='only print the CPU cost of tile operations (needs the tile API; no spilling)',
    )
    args = parser.parse_args(argv)
    params = TerrainParams.from_yaml(CONFIG).replace({
        'grid.resolution_m': args.resolution_m,
        # The tile costs release and restore tiles by hand: the model must not spill them.
        'grid.resident_radius_m': 0.0 if args.tile_costs else args.resident_radius_m,
        'grid.spill_dir': args.spill_dir,
    })
    model = TerrainModel(params)
    if args.tile_costs:
        require_tile_api(model.grid, '--tile-costs')
        tile_costs(model, args)
        return 0
    # The model's own residency (grid.resident_radius_m): spilled in its step.
    residency = model.grid.residency
    drive = Drive(model, args, residency)
    distance_m = args.km * 1e3
    print(
        f'Long drive: Stryker, {args.km:g} km out and back at {args.speed_m_s:g} m/s, '
        f'{args.rate_hz:g} Hz, {args.resolution_m * 100:g} cm grid, '
        f'tile {model.grid.tile_cells} cells, pid {os.getpid()}, numpy {np.__version__}'
        + (f', tiles beyond {args.resident_radius_m:g} m spilled to '
           f'{residency.store.directory}' if residency else ', no spill')
    )
    header = (
        '| distance | RSS | resident tiles | median ms | p99 ms | max ms | mean ms '
        '| step CPU median / p99 / max ms |'
    )
    if residency is not None:
        header += (
            ' spilled tiles | maintain CPU median / p99 / max ms | maintain calls > 0.3 ms |'
        )
    print(header)
    print('|' + '---|' * header.count(' |'))
    start = time.perf_counter()
    out_j, out_s = drive.leg(X0_M, 1.0, distance_m)
    back_j, back_s = drive.leg(X0_M + distance_m, -1.0, distance_m)
    if drive.segment:
        drive.report()
    wall_s = time.perf_counter() - start
    print(
        f'\ncompaction outbound: {out_j / distance_m:.1f} J/m, mean {out_j / out_s:.1f} W; '
        f'return: {back_j / distance_m:.1f} J/m, mean {back_j / back_s:.1f} W '
        f'(return / outbound {back_j / out_j:.3f}); wall {wall_s:.0f} s'
    )
    print(f'compaction energy, all digits: outbound {out_j!r} J, return {back_j!r} J')
    drive.overall()
    model.close()
    if args.attribute:
        drive.attribution()
    if drive.sampler is not None:
        drive.sampler.report()
    return 0


if __name__ == '__main__':
    sys.exit(main())
