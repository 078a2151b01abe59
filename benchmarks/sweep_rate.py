"""
Benchmark of ``terrain-soil-sweep``: cases per minute with 1 and 2 local Ray workers.

Runs the example sweep's drive (the figure-eight scenario, its first ``--duration-s``
seconds, on a 10 cm grid) over a cohesion x saturation grid of ``--cases`` cases,
serially in this process and then on a local Ray session with each worker count.
Prints, per run, the Ray start-up time, the sweep's wall time and the cases per
minute (start-up excluded, the workers' first imports included), and the load
average, since other processes on the machine slow the parallel runs.

Run: ``python benchmarks/sweep_rate.py [--cases N] [--duration-s S] [--workers 1 2]``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import tempfile
import time

from terrain_soil.core.params import TerrainParams
from terrain_soil.sweep.engine import CACHE_DIR, run_sweep
from terrain_soil.sweep.results import prepare_out_dir
from terrain_soil.sweep.runner import scenario_bag, start_ray
from terrain_soil.sweep.spec import parse_spec

ROOT = Path(__file__).resolve().parents[1]


def _spec_tree(cases: int, duration_s: float) -> dict[str, object]:
    """Return a spec of ``cases`` cases: 2 cohesions x ``cases // 2`` saturations."""
    n_sat = max(cases // 2, 1)
    saturations = [round(30.0 + 40.0 * k / max(n_sat - 1, 1), 3) for k in range(n_sat)]
    return {
        'scenario': 'figure_eight',
        'params': str(ROOT / 'config' / 'stryker_cl.yaml'),
        'duration_s': duration_s,
        'set': {'grid.resolution_m': 0.1},
        'grid': {'soil.cohesion_kpa': [15.0, 27.4], 'soil.saturation_pct': saturations},
    }


def _run(tree: dict[str, object], workers: int | None) -> tuple[float, float, int]:
    """Run one sweep in a fresh folder; return Ray start-up and sweep wall time [s], cases."""
    spec = parse_spec(tree, root=ROOT)
    with tempfile.TemporaryDirectory(prefix='sweep_rate_') as tmp:
        out = Path(tmp) / 'out'
        # The scenario bag is written once per folder; write it before the clock starts.
        prepare_out_dir(out)
        scenario_bag(
            'figure_eight',
            spec.base,
            out / CACHE_DIR,
            duration_s=spec.duration_s,
            rate_hz=spec.scenario_rate_hz,
        )
        start = 0.0
        if workers is not None:
            t0 = time.perf_counter()
            start_ray(None, workers)
            start = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = run_sweep(
            spec, out, workers=workers, serial=workers is None, progress=None, plots=False
        )
        wall = time.perf_counter() - t0
        if workers is not None:
            import ray

            ray.shutdown()
    if result.failed:
        sys.exit(f'sweep_rate: {result.failed} cases failed: {result.rows[0]["reason"]}')
    return start, wall, result.ok


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the rates."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    p.add_argument('--cases', type=int, default=16, help='cases of the sweep (even)')
    p.add_argument('--duration-s', type=float, default=20.0, help='cut of the drive [s]')
    p.add_argument('--workers', type=int, nargs='+', default=[1, 2], help='Ray worker counts')
    args = p.parse_args(argv)
    tree = _spec_tree(args.cases, args.duration_s)
    TerrainParams.from_mapping({})  # import and compile before any timing
    print(
        f'{args.cases} cases of figure_eight, first {args.duration_s:g} s, 10 cm grid; '
        f'{os.cpu_count()} cores'
    )
    runs: list[tuple[str, int | None]] = [('serial (no Ray)', None)]
    runs += [(f'Ray, {n} worker{"s" if n > 1 else ""}', n) for n in args.workers]
    for label, workers in runs:
        start, wall, n = _run(tree, workers)
        load = os.getloadavg()[0]
        print(
            f'{label:<18} start-up {start:5.1f} s, sweep {wall:6.1f} s: '
            f'{60.0 * n / wall:6.1f} cases/min (load average {load:.1f})'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
