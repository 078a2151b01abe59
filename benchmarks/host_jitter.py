"""
Benchmark of the host: how often a fixed piece of work takes far longer than it should.

Times the same NumPy work (sort and cumulative sum of 12 000 floats, repeated to take
about ``--work-ms``) ``--iterations`` times, first alone and then with a busy process
beside it on another core (zlib compressing, as the tile writer does when tiles are
spilled). Nothing of terrain_soil runs, so what one iteration takes beyond the median
is the machine's: the scheduler, the hypervisor (on a virtual machine a busy second
virtual CPU can take the first one's physical core for a host time slice), memory.
For each phase it prints the median, the p99 and their ratio, the iterations over
5 ms and over 3 x median, the slowest ones, and the CPU time the hypervisor took from
this guest meanwhile (``steal`` in /proc/stat).

It tells what the step-time targets of ``benchmarks/long_drive.py`` (p99 <= 2 x median,
no step over 5 ms) can mean on the machine at hand: when a fixed 1 ms of work already
has iterations over 5 ms beside a busy core, so does any 1 ms model step there.

Run: ``python benchmarks/host_jitter.py [--iterations N] [--work-ms MS]``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import subprocess
import sys
import time

import numpy as np

BUSY_CODE = (
    'import zlib, numpy as np\n'
    'data = np.random.default_rng(1).random(30000).astype(np.float32).tobytes()\n'
    'while True:\n'
    '    zlib.compress(data, 1)\n'
)


def steal_s() -> float:
    """Return the CPU time the hypervisor has taken from this guest, all CPUs [s]."""
    try:
        fields = Path('/proc/stat').read_text().split('\n', 1)[0].split()
        return int(fields[8]) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return float('nan')


def timed_work(iterations: int, repeats: int, data: np.ndarray) -> np.ndarray:
    """Time ``iterations`` runs of the fixed work [s]."""
    times = np.empty(iterations)
    clock = time.perf_counter
    for i in range(iterations):
        start = clock()
        for _ in range(repeats):
            np.cumsum(np.sort(data))
        times[i] = clock() - start
    return times


def repeats_for(work_ms: float, data: np.ndarray) -> int:
    """Return how many repeats of the work take about ``work_ms``."""
    timed_work(200, 1, data)
    one_s = float(np.median(timed_work(500, 1, data)))
    return max(1, round(work_ms * 1e-3 / one_s))


def row(name: str, times_s: np.ndarray, steal: float) -> str:
    """Format one phase as a table row."""
    ms = times_s * 1e3
    median, p99 = float(np.median(ms)), float(np.percentile(ms, 99))
    slowest = ', '.join(f'{v:.1f}' for v in np.sort(ms)[-3:][::-1])
    return (
        f'| {name} | {len(ms)} | {median:.3f} | {p99:.3f} | {p99 / median:.2f} | '
        f'{int((ms > 5.0).sum())} | {int((ms > 3.0 * median).sum())} | {slowest} | '
        f'{steal:.2f} |'
    )


def main(argv: list[str] | None = None) -> int:
    """Run both phases and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--iterations', type=int, default=40000, help='iterations per phase')
    parser.add_argument(
        '--work-ms', type=float, default=1.0, help='duration of one iteration, about [ms]'
    )
    args = parser.parse_args(argv)
    if args.iterations < 100 or not args.work_ms > 0.0:
        parser.error('--iterations must be at least 100 and --work-ms positive')
    data = np.random.default_rng(0).random(12000)
    repeats = repeats_for(args.work_ms, data)
    print(
        f'Host jitter: {repeats} x (sort + cumsum of 12 000 floats), {os.cpu_count()} CPUs, '
        f'pid {os.getpid()}, numpy {np.__version__}'
    )
    print(
        '| phase | iterations | median ms | p99 ms | p99 / median | over 5 ms '
        '| over 3 x median | slowest ms | steal s |'
    )
    print('|' + '---|' * 9)
    steal0 = steal_s()
    alone = timed_work(args.iterations, repeats, data)
    print(row('alone', alone, steal_s() - steal0), flush=True)
    busy = subprocess.Popen([sys.executable, '-c', BUSY_CODE])
    try:
        time.sleep(0.5)
        steal0 = steal_s()
        beside = timed_work(args.iterations, repeats, data)
        print(row('beside a busy core (zlib)', beside, steal_s() - steal0), flush=True)
    finally:
        busy.kill()
        busy.wait()
    return 0


if __name__ == '__main__':
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
