"""
The ``terrain-soil-sweep SPEC.yaml --out DIR [--address ADDR] [--workers N]`` command.

See :mod:`terrain_soil.sweep.spec` for the spec and :func:`terrain_soil.sweep.engine.run_sweep`
for what it writes. A spec, option or output folder that is refused is reported in one
line on stderr with exit code 2; Ctrl-C stops the sweep with exit code 130, keeping the
cases done (a rerun resumes).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys

from terrain_soil.sweep.engine import run_sweep
from terrain_soil.sweep.errors import EXIT_INTERRUPTED, EXIT_REFUSED, SweepError
from terrain_soil.sweep.spec import load_spec

__all__ = ['build_parser', 'main']

PROG = 'terrain-soil-sweep'


def build_parser() -> argparse.ArgumentParser:
    """Return the ``terrain-soil-sweep`` argument parser."""
    p = argparse.ArgumentParser(
        prog=PROG,
        description='Run a parameter sweep of the terrain model (every case as '
        'terrain-soil-eval runs it) on Ray, locally or on a cluster, and write '
        'results.csv, results.parquet and figures.',
    )
    p.add_argument('spec', type=Path, help='sweep spec (YAML): drive, params, grid or samples')
    p.add_argument('--out', type=Path, required=True, help='output folder (resumed if rerun)')
    p.add_argument(
        '--address',
        default=None,
        help='address of a running Ray cluster (`ray start --head` prints it); '
        'default: a local Ray session on this machine',
    )
    p.add_argument(
        '--workers',
        type=int,
        default=None,
        help='cases run in parallel by the local session (default: all cores)',
    )
    p.add_argument(
        '--serial',
        action='store_true',
        help='run the cases one after another in this process, without Ray',
    )
    p.add_argument(
        '--limit',
        type=int,
        default=None,
        metavar='N',
        help='run at most N of the cases still to do (a rerun does the rest)',
    )
    p.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``terrain-soil-sweep``; 0 when every case ran, 1 with failed cases, 2 refused."""
    args = build_parser().parse_args(argv)
    if args.address is not None and args.serial:
        print(f'{PROG}: error: --address and --serial exclude each other', file=sys.stderr)
        return EXIT_REFUSED
    if args.workers is not None and args.workers < 1:
        print(f'{PROG}: error: --workers must be a positive integer', file=sys.stderr)
        return EXIT_REFUSED
    try:
        spec = load_spec(args.spec)
        result = run_sweep(
            spec,
            args.out,
            address=args.address,
            workers=args.workers,
            serial=args.serial,
            progress=sys.stderr,
            plots=not args.no_plots,
            limit=args.limit,
        )
    except SweepError as err:
        print(f'{PROG}: error: {err}', file=sys.stderr)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; rerun the same command to resume', file=sys.stderr)
        return EXIT_INTERRUPTED
    done = f'{result.ok} ok, {result.failed} failed of {result.cases} cases'
    if result.skipped:
        done += f' ({result.skipped} done by an earlier run)'
    left = result.cases - len(result.rows)
    if result.interrupted:
        print(
            f'{PROG}: interrupted with {left} cases to do ({done}); rerun the same command '
            'to resume',
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if left:
        print(f'{done}; {left} cases to do (rerun to go on)')
    else:
        print(f'{done} in {result.wall_time_s:.1f} s')
    print(f'wrote {", ".join(p.name for p in result.files)} to {args.out}')
    return 1 if result.failed else 0
