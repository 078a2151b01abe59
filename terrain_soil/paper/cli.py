"""
The command ``terrain-soil-paper OUT_DIR [--params YAML] [--calibrate] [--ray]``.

Writes the table of each number the paper reports beside the model's
(``paper_table.md``), the same rows as CSV (``paper_results.csv``) and one PNG
per figure; with ``--calibrate``, runs the search of the free parameters
instead and writes ``calibration.csv``. The sweeps (and the search) run as
tasks of the sweep executor, in this process or, with ``--ray [--address ADDR]
[--workers N]``, as Ray tasks; the files are the same either way.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
import importlib.util
from pathlib import Path
import sys
import time

from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.paper.calibration import (
    calibrate,
    CALIBRATION_FILE,
    describe_candidate,
    write_calibration,
)
from terrain_soil.paper.figures import write_figures
from terrain_soil.paper.table import PaperResults, RESULTS_FILE, run_paper, TABLE_FILE, write_table
from terrain_soil.report.outputs import replace_atomically
from terrain_soil.sweep.errors import EXIT_INTERRUPTED, INSTALL_HINT, SweepError

__all__ = ['build_parser', 'main', 'write_outputs']


def write_outputs(
    results: PaperResults,
    out_dir: str | Path,
    *,
    progress: Callable[[str], None] = lambda _msg: None,
) -> list[Path]:
    """
    Write the table (markdown and CSV) and every figure into a directory.

    Parameters
    ----------
    results : PaperResults
        From :func:`~terrain_soil.paper.table.run_paper`.
    out_dir : str or Path
        Directory, created if missing.
    progress : callable, optional
        Called with a one-line message per file written.

    Returns
    -------
    list of Path
        Files written.

    Raises
    ------
    OSError
        When the directory or a file cannot be written.

    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = write_table(results.rows, out)
    progress(f'wrote {TABLE_FILE} and {RESULTS_FILE}')
    written += write_figures(results, out, progress=progress)
    return written


def build_parser() -> argparse.ArgumentParser:
    """Build the command's argument parser."""
    parser = argparse.ArgumentParser(
        prog='terrain-soil-paper',
        description="Reproduce the paper's Section 4 results: table, CSV and figures.",
    )
    parser.add_argument('out_dir', type=Path, help='directory for the table, CSV and PNGs')
    parser.add_argument(
        '--params',
        type=Path,
        metavar='YAML',
        help='ROS parameters file (default: the schema defaults)',
    )
    parser.add_argument(
        '--calibrate',
        action='store_true',
        help="search the free parameters against the paper's Fig. 5-8 numbers, "
        'print the best and write calibration.csv, instead of the figures',
    )
    parser.add_argument(
        '--ray',
        action='store_true',
        help='run the sweeps (or the search) as Ray tasks instead of in this process; '
        'the files are the same',
    )
    parser.add_argument(
        '--address',
        metavar='ADDR',
        default=None,
        help='with --ray: address of a running Ray cluster (`ray start --head` prints it); '
        'default: a local Ray session on 127.0.0.1',
    )
    parser.add_argument(
        '--workers',
        metavar='N',
        type=int,
        default=None,
        help='with --ray: tasks run in parallel by the local session (default: all cores)',
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """
    Console entry point ``terrain-soil-paper OUT_DIR [--params YAML] [--calibrate] [--ray]``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    int
        0 on success, 2 on an unusable parameter file, output directory or Ray
        option, 130 after Ctrl-C.

    """
    args = build_parser().parse_args([str(a) for a in (sys.argv[1:] if argv is None else argv)])
    refused = _refused_options(args)
    if refused:
        _fail(refused)
        return 2
    where = {'serial': not args.ray, 'address': args.address, 'workers': args.workers}
    start = time.perf_counter()

    def progress(message: str) -> None:
        print(f'[{time.perf_counter() - start:5.1f} s] {message}', flush=True)

    try:
        params = (
            TerrainParams.from_yaml(args.params) if args.params else TerrainParams.from_mapping()
        )
        args.out_dir.mkdir(parents=True, exist_ok=True)
        if args.calibrate:
            candidates = calibrate(params, **where)
            replace_atomically(
                args.out_dir / CALIBRATION_FILE, lambda path: write_calibration(path, candidates)
            )
            for rank, cand in enumerate(candidates[:10], start=1):
                print(f'{rank:2d}. {describe_candidate(cand)}')
            best = candidates[0].as_params()
            print('best: ' + ', '.join(f'{k} = {v:g}' for k, v in best.items()))
            progress(f'wrote {CALIBRATION_FILE}')
            return 0
        results = run_paper(params, progress=progress, **where)
        write_outputs(results, args.out_dir, progress=progress)
    except ParamError as err:
        _fail(str(err))
        return 2
    except OSError as err:
        _fail(f'cannot write to {args.out_dir}: {err}')
        return 2
    except SweepError as err:
        _fail(str(err))
        return 2
    except KeyboardInterrupt:
        _fail('interrupted')
        return EXIT_INTERRUPTED
    return 0


def _refused_options(args: argparse.Namespace) -> str:
    """Return why the Ray options cannot be used, or an empty string."""
    if not args.ray and (args.address is not None or args.workers is not None):
        return '--address and --workers need --ray'
    if args.workers is not None and args.workers < 1:
        return f'--workers must be a positive integer, got {args.workers}'
    if args.ray and importlib.util.find_spec('ray') is None:
        return f'Ray is not installed; install it with {INSTALL_HINT}, or run without --ray'
    return ''


def _fail(message: str) -> None:
    # One line on stderr: YAML parser messages span several.
    print('terrain-soil-paper: ' + ' '.join(message.split()), file=sys.stderr)


if __name__ == '__main__':
    sys.exit(main())
