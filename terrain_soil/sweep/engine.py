"""
The sweep engine: every case of a spec as one Ray task, results streamed to files.

:func:`run_sweep` expands the spec into cases, skips those an earlier run in the
same folder finished (``status`` ok), writes the scenario bags once, and runs the
rest as Ray tasks (or in this process with ``serial=True``) through
:func:`terrain_soil.sweep.executor.run_tasks`; each case is
:func:`terrain_soil.sweep.runner.evaluate_case`, the code path of
``terrain-soil-eval``. After each finished case the rows so far are written to
``results.csv`` and ``results.parquet`` (in case order, by rename); a case that
fails is recorded with its one-line reason and the sweep goes on. Ctrl-C cancels
the outstanding tasks and keeps what is done.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import os
from pathlib import Path
import shutil
import sys
import time
from typing import Any, TextIO

from terrain_soil.bag.errors import BagEvalError
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.demo.scenarios import ScenarioError
from terrain_soil.sweep.errors import SweepError
from terrain_soil.sweep.executor import run_tasks, TaskFailure
from terrain_soil.sweep.results import (
    columns,
    failed_row,
    metrics_of,
    prepare_out_dir,
    read_rows,
    write_rows,
)
from terrain_soil.sweep.runner import case_params, evaluate_case, scenario_bag
from terrain_soil.sweep.spec import Case, SweepSpec

__all__ = ['CASES_DIR', 'CACHE_DIR', 'SweepResult', 'run_case', 'run_sweep']

#: Folder of the per-case outputs inside the output folder.
CASES_DIR = 'cases'
#: Folder of the scenario bags inside the output folder.
CACHE_DIR = 'bags'
# Files of an evaluation that each ``keep`` keeps (None: all).
_KEPT = {'summary': ('summary.json',), 'csv': ('summary.json', 'wheels.csv'), 'all': None}
# Results are rewritten at most this often while cases stream in, and always at the end [s].
_WRITE_INTERVAL_S = 1.0


@dataclass
class SweepResult:
    """
    What :func:`run_sweep` did.

    Attributes
    ----------
    rows : list of dict
        One per finished case, in case order (also in ``results.parquet``).
    cases : int
        Cases of the spec.
    ok, failed : int
        Cases that finished and that failed, this run and earlier ones.
    skipped : int
        Cases an earlier run had finished, not run again.
    interrupted : bool
        True when Ctrl-C stopped the sweep (the cases done are kept).
    files : list of Path
        Files written (results and plots).
    wall_time_s : float
        Duration of the run [s].

    """

    rows: list[dict[str, Any]]
    cases: int
    ok: int
    failed: int
    skipped: int
    interrupted: bool
    files: list[Path] = field(default_factory=list)
    wall_time_s: float = 0.0


def _one_line(err: BaseException) -> str:
    text = ' '.join(str(err).split())
    if isinstance(err, (ParamError, BagEvalError, ScenarioError, SweepError)):
        return text or type(err).__name__
    return f'{type(err).__name__}: {text}' if text else type(err).__name__


def run_case(
    bag: Path,
    params: TerrainParams,
    *,
    case_dir: Path,
    rate_hz: float | None,
    keep: str,
) -> dict[str, Any]:
    """
    Run one case and return its metric columns; a failure is returned, not raised.

    The evaluation writes into a temporary folder beside ``case_dir``, which then
    becomes ``case_dir`` holding only the files ``keep`` asks for.

    Parameters
    ----------
    bag : Path
        Input bag of the case.
    params : TerrainParams
        Parameters of the case.
    case_dir : Path
        Folder of the case's kept outputs (replaced).
    rate_hz : float, optional
        Model step rate [Hz]; the parameters' ``update_rate_hz`` when None.
    keep : str
        ``summary``, ``csv`` or ``all`` (see :data:`~terrain_soil.sweep.spec.KEEP_CHOICES`).

    Returns
    -------
    dict
        The metric columns (:data:`~terrain_soil.sweep.results.METRIC_COLUMNS`).

    """
    tmp = case_dir.with_name(f'.{case_dir.name}.tmp-{os.getpid()}')
    try:
        if tmp.exists():
            shutil.rmtree(tmp)
        result = evaluate_case(bag, params, out_dir=tmp, rate_hz=rate_hz, plots=keep == 'all')
        kept = _KEPT[keep]
        if kept is not None:
            for path in tmp.iterdir():
                if path.is_dir() and path.name not in kept:
                    shutil.rmtree(path)
                elif path.name not in kept:
                    path.unlink()
        if case_dir.exists():
            shutil.rmtree(case_dir)
        tmp.rename(case_dir)
        return metrics_of(result)
    except Exception as err:  # noqa: BLE001 - any failure of a case is recorded, not raised
        return failed_row(_one_line(err))
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


class _Progress:
    """Cases done and failed with an ETA: a bar on a terminal, else one line per case."""

    def __init__(self, total: int, todo: int, stream: TextIO | None, axes: list[str]) -> None:
        self.total, self.todo, self.stream, self.axes = total, todo, stream, axes
        self.tty = bool(stream is not None and stream.isatty())
        self.ran = self.ok = self.failed = 0
        self.start = time.perf_counter()

    def eta(self) -> str:
        if self.ran == 0:
            return '?'
        left = (time.perf_counter() - self.start) / self.ran * (self.todo - self.ran)
        return f'{int(left // 60)}m{int(left % 60):02d}s'

    def update(self, case: Case, row: Mapping[str, Any]) -> None:
        self.ran += 1
        self.ok += row['status'] == 'ok'
        self.failed += row['status'] != 'ok'
        if self.stream is None:
            return
        if self.tty:
            width = 30
            filled = int(width * self.ran / max(self.todo, 1))
            bar = '#' * filled + '.' * (width - filled)
            self.stream.write(
                f'\r[{bar}] {self.ran}/{self.todo} done, {self.failed} failed, ETA {self.eta()} '
            )
        else:
            values = ' '.join(f'{n}={case.values[n]}' for n in self.axes)
            what = (
                f'{row["energy_per_distance_j_m"]} J/m, {row["wall_time_s"]} s'
                if row['status'] == 'ok'
                else f'failed: {row["reason"]}'
            )
            self.stream.write(
                f'case {case.index + 1}/{self.total} {case.drive.label} {values}: {what} '
                f'({self.ran}/{self.todo}, ETA {self.eta()})\n'
            )
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None and self.tty and self.ran:
            self.stream.write('\n')
            self.stream.flush()


@dataclass
class _Job:
    case: Case
    bag: Path
    params: TerrainParams


def _prepare(
    spec: SweepSpec, todo: list[Case], out_dir: Path
) -> tuple[list[_Job], dict[int, dict[str, Any]]]:
    """Return the jobs to run, and the failed rows of cases that cannot start."""
    jobs: list[_Job] = []
    failed: dict[int, dict[str, Any]] = {}
    for case in todo:
        try:
            params = case_params(spec.base, case.values)
            if case.drive.kind == 'scenario':
                bag = scenario_bag(
                    case.drive.name,
                    params,
                    out_dir / CACHE_DIR,
                    duration_s=spec.duration_s,
                    rate_hz=spec.scenario_rate_hz,
                )
            else:
                assert case.drive.path is not None
                bag = case.drive.path.resolve()
        except (ParamError, ScenarioError, BagEvalError) as err:
            failed[case.index] = failed_row(_one_line(err))
            continue
        jobs.append(_Job(case, bag, params))
    return jobs, failed


def _row(case: Case, metrics: Mapping[str, Any]) -> dict[str, Any]:
    return {
        'case': case.index,
        'case_id': case.case_id,
        'drive': case.drive.label,
        **case.values,
        **metrics,
    }


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    address: str | None = None,
    workers: int | None = None,
    serial: bool = False,
    progress: TextIO | None = sys.stderr,
    plots: bool = True,
    limit: int | None = None,
) -> SweepResult:
    """
    Run every case of a sweep not yet done in ``out_dir`` and write the results.

    Parameters
    ----------
    spec : SweepSpec
        What to run (:func:`terrain_soil.sweep.spec.load_spec`).
    out_dir : str or Path
        Output folder: new, empty, or of an earlier run of the sweep (resumed).
    address : str, optional
        Ray cluster address; a local Ray session when None.
    workers : int, optional
        Parallel cases of a local session; all cores when None.
    serial : bool, default False
        Run the cases one after another in this process, without Ray.
    progress : TextIO, optional
        Stream of the progress (a bar on a terminal, one line per case otherwise).
    plots : bool, default True
        Draw the sweep's figures when every case has run.
    limit : int, optional
        Run at most this many of the cases still to do (the rest on a rerun).

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepError
        For an output folder it refuses, or when Ray cannot start.

    """
    wall0 = time.perf_counter()
    out = Path(out_dir).resolve()
    prepare_out_dir(out)
    _remove_leftovers(out)
    cases = spec.cases()
    by_id = {c.case_id: c for c in cases}
    earlier = [r for r in read_rows(out) if r.get('status') == 'ok']
    strangers = [r for r in earlier if r['case_id'] not in by_id]
    if strangers:
        raise SweepError(
            f'--out {out} holds {len(strangers)} finished cases this spec does not have '
            '(another drive, parameters or axes); give a new --out'
        )
    rows: dict[int, dict[str, Any]] = {}
    for r in earlier:
        case = by_id[r['case_id']]
        rows[case.index] = {**r, 'case': case.index}
    skipped = len(rows)
    todo = [c for c in cases if c.index not in rows]
    if limit is not None:
        todo = todo[: max(limit, 0)]
    names = columns(spec.axes)
    bar = _Progress(len(cases), len(todo), progress, spec.axes)
    last_write = [0.0]

    def record(case: Case, metrics: Mapping[str, Any]) -> None:
        rows[case.index] = _row(case, metrics)
        bar.update(case, rows[case.index])
        now = time.perf_counter()
        if now - last_write[0] >= _WRITE_INTERVAL_S:
            write_rows(out, [rows[k] for k in sorted(rows)], names)
            last_write[0] = now

    interrupted = False
    try:
        jobs, cannot = _prepare(spec, todo, out)
        for index, metrics in cannot.items():
            record(cases[index], metrics)
        (out / CASES_DIR).mkdir(exist_ok=True)

        def finished(index: int, metrics: Any) -> None:
            if isinstance(metrics, TaskFailure):
                # Only a crashed worker gets here: run_case returns its own failures.
                metrics = failed_row(_one_line(metrics.error).split(' Traceback')[0][:300])
            record(jobs[index].case, metrics)

        run_tasks(
            run_case,
            [_task(job, spec, out) for job in jobs],
            serial=serial,
            address=address,
            workers=workers,
            on_result=finished,
        )
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        write_rows(out, [rows[k] for k in sorted(rows)], names)
    ordered = [rows[k] for k in sorted(rows)]
    n_ok = sum(r['status'] == 'ok' for r in ordered)
    complete = len(ordered) == len(cases)
    files = [out / 'results.csv', out / 'results.parquet']
    if plots and complete and n_ok and spec.axes:
        from terrain_soil.report.sweep_plots import plot_sweep

        files += plot_sweep(out, ordered, grid_axes=list(spec.grid), sample_axes=list(spec.ranges))
    return SweepResult(
        rows=ordered,
        cases=len(cases),
        ok=n_ok,
        failed=len(ordered) - n_ok,
        skipped=skipped,
        interrupted=interrupted,
        files=files,
        wall_time_s=time.perf_counter() - wall0,
    )


def _remove_leftovers(out: Path) -> None:
    """Remove the temporary folders of cases and bags a stopped run of ours left."""
    for folder in (out / CASES_DIR, out / CACHE_DIR):
        for path in folder.glob('.*.tmp-*') if folder.is_dir() else ():
            shutil.rmtree(path, ignore_errors=True)


def _task(job: _Job, spec: SweepSpec, out: Path) -> dict[str, Any]:
    """Return the keyword arguments of :func:`run_case` for one job."""
    return {
        'bag': job.bag,
        'params': job.params,
        'case_dir': out / CASES_DIR / job.case.case_id,
        'rate_hz': spec.rate_hz,
        'keep': spec.keep,
    }
