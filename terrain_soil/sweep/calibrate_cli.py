"""
The ``terrain-soil-calibrate BAG --params P --measured CSV --fit NAMES --out DIR`` command.

Fits soil parameters to measured series of the drive in ``BAG``
(:mod:`terrain_soil.sweep.calibrate`) and writes ``fit.json``,
``fitted_params.yaml`` and the residual plots
(:mod:`terrain_soil.sweep.calibrate_outputs`). The evaluations run as Ray tasks on a
local loopback-only session (or a cluster with ``--address``), or in this process
with ``--serial``. A CSV, option, bag or output folder that cannot be used is refused
with one line on stderr and exit code 2; Ctrl-C ends it with exit code 130.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys
import time

from terrain_soil.bag.errors import BagEvalError
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.sweep.calibrate import (
    calibrate,
    Calibration,
    CONFIDENCE,
    CORRELATION_LIMIT,
    fit_specs,
    indistinguishable_pairs,
    read_measured,
    residual_scales,
)
from terrain_soil.sweep.calibrate_outputs import (
    check_out_dir,
    fit_document,
    write_results,
)
from terrain_soil.sweep.errors import EXIT_INTERRUPTED, EXIT_REFUSED, SweepError
from terrain_soil.sweep.measured import QUANTITIES, SCALE_METHODS
from terrain_soil.sweep.runner import start_ray

__all__ = ['build_parser', 'main']

PROG = 'terrain-soil-calibrate'


def _names(text: str) -> list[str]:
    """Split a comma-separated option into its names."""
    return [n.strip() for n in text.split(',') if n.strip()]


def build_parser() -> argparse.ArgumentParser:
    """Build the ``terrain-soil-calibrate`` argument parser."""
    p = argparse.ArgumentParser(
        prog=PROG,
        description='Fit soil parameters to measured series of a recorded drive (weighted '
        'least squares, SciPy) and write fit.json, fitted_params.yaml and residual plots.',
    )
    p.add_argument('bag', type=Path, help='rosbag2 folder of the drive (with metadata.yaml)')
    p.add_argument(
        '--params', type=Path, required=True, help='ROS 2 parameters file to start from'
    )
    p.add_argument(
        '--measured',
        type=Path,
        required=True,
        help='CSV with time_s, wheel and any of ' + ', '.join(QUANTITIES) + ' (as wheels.csv)',
    )
    p.add_argument(
        '--fit',
        type=_names,
        action='extend',
        required=True,
        metavar='NAMES',
        help='comma-separated schema names to fit, e.g. '
        'soil.preconsolidation_stress_kpa,soil.shear_modulus_m',
    )
    p.add_argument('--out', type=Path, required=True, help='output folder')
    p.add_argument(
        '--quantities',
        type=_names,
        default=None,
        metavar='COLUMNS',
        help='fit to these measured columns only (default: every one the CSV has)',
    )
    p.add_argument(
        '--scale',
        choices=sorted(SCALE_METHODS),
        default='std',
        help="residual scale per quantity: the measured series' standard deviation (std) "
        'or 1.4826 x its median absolute deviation (mad)',
    )
    p.add_argument(
        '--rate-hz',
        type=float,
        default=None,
        help="model step rate in bag time [Hz] (default: the parameters' update_rate_hz)",
    )
    p.add_argument(
        '--max-iterations',
        type=int,
        default=50,
        help='largest number of central evaluations of the optimizer (default 50)',
    )
    p.add_argument('--serial', action='store_true', help='evaluate in this process, no Ray')
    p.add_argument(
        '--workers', type=int, default=None, help='CPUs of the local Ray session (default: all)'
    )
    p.add_argument('--address', default=None, help='address of a running Ray cluster')
    p.add_argument('--force', action='store_true', help='replace a previous result in --out')
    p.add_argument('--no-plots', action='store_true', help='skip the residual plots')
    return p


def _report(cal: Calibration, elapsed_s: float, runner: str) -> None:
    """Print the fitted values, their intervals and what the drive cannot tell apart."""
    print(
        f'fitted {len(cal.names)} parameter(s) to {cal.rows} scaled residuals in '
        f'{cal.evaluations} evaluations ({runner}, {elapsed_s:.1f} s); cost '
        f'{cal.start_cost:.6g} -> {cal.cost:.6g}'
    )
    for name in cal.names:
        interval = cal.intervals[name]
        shown = (
            'not determined by this drive'
            if interval is None
            else f'± {0.5 * (interval[1] - interval[0]):.3g} ({100 * CONFIDENCE:g} % interval)'
        )
        print(f'  {name} = {cal.values[name]:.6g} {shown}, start {cal.start[name]:.6g}')
    pairs = indistinguishable_pairs(cal.names, cal.correlation)
    for a, b, r in pairs:
        print(f'{a} and {b} cannot be told apart by this drive (correlation {r:+.3f})')
    if len(cal.names) > 1 and not pairs:
        worst = max(
            (
                abs(float(cal.correlation[i, j]))
                for i in range(len(cal.names))
                for j in range(i + 1, len(cal.names))
            ),
            default=0.0,
        )
        print(
            f'every pair can be told apart by this drive (largest |correlation| {worst:.3f}, '
            f'limit {CORRELATION_LIMIT:g})'
        )


def _run(args: argparse.Namespace) -> int:
    """Check everything cheap first, then start Ray, fit, write and report."""
    params = TerrainParams.from_yaml(args.params)
    fit_specs(args.fit)
    measured = read_measured(args.measured, params.wheel_names, quantities=args.quantities)
    residual_scales(measured, method=args.scale)
    check_out_dir(args.out, force=args.force)
    if args.rate_hz is not None and not args.rate_hz > 0.0:
        raise SweepError(f'--rate-hz must be a positive number, got {args.rate_hz!r}')
    if args.max_iterations < 1:
        raise SweepError(f'--max-iterations must be positive, got {args.max_iterations}')
    ray = None
    started = False
    if not args.serial:
        # A session this process already runs (a test's, a notebook's) is left running.
        running = 'ray' in sys.modules and sys.modules['ray'].is_initialized()
        ray = start_ray(args.address, args.workers)
        started = not running
    runner = 'serial' if ray is None else 'ray'
    try:
        wall0 = time.perf_counter()
        cal = calibrate(
            args.bag,
            params,
            measured,
            args.fit,
            ray=ray,
            rate_hz=args.rate_hz,
            scale_method=args.scale,
            max_iterations=args.max_iterations,
            progress=sys.stderr,
        )
        elapsed = time.perf_counter() - wall0
    finally:
        if started:
            ray.shutdown()
    rate = float(params['update_rate_hz'] if args.rate_hz is None else args.rate_hz)
    document = fit_document(
        cal, measured, bag=args.bag, params_path=args.params, rate_hz=rate, runner=runner
    )
    files = write_results(args.out, cal, measured, params, document, plots=not args.no_plots)
    for note in cal.notes:
        print(f'note: {note}', file=sys.stderr)
    if not cal.success:
        print(f'note: the optimizer stopped without converging: {cal.message}', file=sys.stderr)
    _report(cal, elapsed, runner)
    print(f'wrote {", ".join(f.name for f in files)} to {args.out}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``terrain-soil-calibrate``; 0 on success, 2 when refused, 130 on Ctrl-C."""
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except (SweepError, ParamError, BagEvalError) as err:
        reason = ' '.join(str(err).split())
        print(f'{PROG}: error: {reason}', file=sys.stderr)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == '__main__':
    sys.exit(main())
