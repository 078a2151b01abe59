"""
The results of a sweep: one row per case, ``results.csv`` and ``results.parquet``.

A row holds the case (``case``, ``case_id``, ``drive``), the varied values in
columns named by the parameter, ``status`` (``ok`` or ``failed``) with a one-line
``reason``, and the figures of the case's ``summary.json`` (:data:`METRIC_COLUMNS`).
Both files are written to a temporary name in the output folder and renamed, so
neither is ever half-written; the folder carries a marker file so that the tool
never writes into a folder it did not make.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any

from terrain_soil.bag.evaluate import EvalResult
from terrain_soil.core.params import SCHEMA
from terrain_soil.core.results import MECHANISMS
from terrain_soil.report.log import field_of
from terrain_soil.sweep.errors import INSTALL_HINT, SweepError

__all__ = [
    'CASE_COLUMNS',
    'CSV_NAME',
    'MARKER_NAME',
    'METRIC_COLUMNS',
    'PARQUET_NAME',
    'columns',
    'failed_row',
    'metrics_of',
    'prepare_out_dir',
    'read_rows',
    'write_rows',
]

CSV_NAME = 'results.csv'
PARQUET_NAME = 'results.parquet'
#: The marker of an output folder of ``terrain-soil-sweep``.
MARKER_NAME = '.terrain_soil_sweep'

#: Columns before the varied values.
CASE_COLUMNS = ('case', 'case_id', 'drive')
#: Columns after the varied values: status, then the figures of each case.
METRIC_COLUMNS = (
    'status',
    'reason',
    'energy_j',
    *(f'energy_{m}_j' for m in MECHANISMS),
    'energy_per_distance_j_m',
    'distance_m',
    'duration_s',
    'peak_power_w',
    'mean_power_w',
    'max_sinkage_m',
    'mean_sinkage_m',
    'min_slide_out_margin',
    'steps',
    'stale_steps',
    'wall_time_s',
)
_INT_COLUMNS = ('case', 'steps', 'stale_steps')
_STR_COLUMNS = ('case_id', 'drive', 'status', 'reason')
_SCHEMA_TYPES = {spec.name: spec.value_type for spec in SCHEMA}


def columns(axes: Sequence[str]) -> list[str]:
    """Return the column names of a sweep varying ``axes``, in file order."""
    return [*CASE_COLUMNS, *axes, *METRIC_COLUMNS]


def _rounded(value: float, digits: int) -> float | None:
    """Round as the evaluator's summary does (None for NaN or inf)."""
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def metrics_of(result: EvalResult) -> dict[str, Any]:
    """
    Return the figures of one evaluation for its row.

    All but two are copied from its ``summary.json``: ``mean_sinkage_m`` is the
    mean over steps and wheels of the sinkage (rounded to the micrometre, as the
    summary's sinkages are) and ``wall_time_s`` the evaluator's wall time.

    Parameters
    ----------
    result : EvalResult
        Of :func:`terrain_soil.sweep.runner.evaluate_case`.

    Returns
    -------
    dict
        Column -> value; energies [J], energy per metre [J/m], lengths [m],
        powers [W], times [s].

    """
    s = result.summary
    table = result.log.arrays()['table']
    sinkage = field_of(table, 'sinkage_m') if len(table) else None
    row: dict[str, Any] = {
        'status': 'ok',
        'reason': '',
        'energy_j': s['energy_j'],
        **{f'energy_{m}_j': s['energy_by_mechanism_j'][m] for m in MECHANISMS},
        'energy_per_distance_j_m': s['energy_per_distance_j_m'],
        'distance_m': s['distance_m'],
        'duration_s': s['duration_s'],
        'peak_power_w': s['peak_power_w'],
        'mean_power_w': s['mean_power_w'],
        'max_sinkage_m': s['max_sinkage_m'],
        'mean_sinkage_m': None if sinkage is None else _rounded(sinkage.mean(), 6),
        'min_slide_out_margin': s['min_slide_out_margin'],
        'steps': s['steps'],
        'stale_steps': s['stale_steps'],
        'wall_time_s': round(result.wall_time_s, 3),
    }
    return row


def failed_row(reason: str) -> dict[str, Any]:
    """Return the metric columns of a case that failed, with its one-line reason."""
    row: dict[str, Any] = dict.fromkeys(METRIC_COLUMNS)
    row.update(status='failed', reason=' '.join(reason.split()) or 'failed')
    return row


# --- the output folder ----------------------------------------------------------------
def prepare_out_dir(out_dir: Path) -> None:
    """
    Make ``out_dir`` a sweep's folder, refusing one that holds files of anyone else.

    Parameters
    ----------
    out_dir : Path
        Output folder: new, empty, or of an earlier run of this tool (with its marker).

    Raises
    ------
    SweepError
        When ``out_dir`` is a file, or a folder with files but no marker.

    """
    marker = out_dir / MARKER_NAME
    if out_dir.exists() and not out_dir.is_dir():
        raise SweepError(f'--out {out_dir} is a file; give a folder')
    if out_dir.is_dir() and any(out_dir.iterdir()) and not marker.is_file():
        raise SweepError(
            f'--out {out_dir} holds files terrain-soil-sweep did not write; '
            'give a new or empty folder'
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    if not marker.is_file():
        text = json.dumps({'tool': 'terrain-soil-sweep', 'format': 1}) + '\n'
        _replace(marker, text.encode())


def _replace(path: Path, data: bytes) -> None:
    """Write a file to a temporary name beside it and rename it into place."""
    tmp = path.with_name(f'.{path.name}.tmp-{os.getpid()}')
    tmp.write_bytes(data)
    os.replace(tmp, path)


# --- CSV and Parquet ------------------------------------------------------------------
def _csv_cell(value: Any) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back as the same double
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return str(value)


def _pyarrow() -> tuple[Any, Any]:
    """Return ``pyarrow`` and ``pyarrow.parquet``, imported here (a one-line error without)."""
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError as err:
        raise SweepError(f'pyarrow is not installed; install it with {INSTALL_HINT}') from err
    return pyarrow, pyarrow.parquet


def _arrow_type(name: str) -> Any:
    pa, _ = _pyarrow()

    kind = _SCHEMA_TYPES.get(name)
    if name in _INT_COLUMNS or kind == 'integer':
        return pa.int64()
    if name in _STR_COLUMNS or kind == 'string':
        return pa.string()
    if kind == 'bool':
        return pa.bool_()
    if kind == 'double_array':
        return pa.list_(pa.float64())
    if kind == 'string_array':
        return pa.list_(pa.string())
    return pa.float64()


def write_rows(out_dir: Path, rows: Sequence[Mapping[str, Any]], names: Sequence[str]) -> None:
    """
    Write ``results.csv`` and ``results.parquet``, each by a rename of a whole file.

    Parameters
    ----------
    out_dir : Path
        The sweep's folder.
    rows : sequence of Mapping
        One per case, in case order.
    names : sequence of str
        The columns, from :func:`columns`.

    """
    pa, pq = _pyarrow()
    text = io.StringIO()
    writer = csv.writer(text, lineterminator='\n')
    writer.writerow(names)
    for row in rows:
        writer.writerow([_csv_cell(row.get(n)) for n in names])
    _replace(out_dir / CSV_NAME, text.getvalue().encode())
    schema = pa.schema([(n, _arrow_type(n)) for n in names])
    table = pa.Table.from_pylist([{n: row.get(n) for n in names} for row in rows], schema=schema)
    tmp = out_dir / f'.{PARQUET_NAME}.tmp-{os.getpid()}'
    pq.write_table(table, tmp)
    os.replace(tmp, out_dir / PARQUET_NAME)


def read_rows(out_dir: Path) -> list[dict[str, Any]]:
    """
    Read the rows of an earlier run from ``results.parquet`` (none when it is absent).

    Parameters
    ----------
    out_dir : Path
        The sweep's folder.

    Returns
    -------
    list of dict

    Raises
    ------
    SweepError
        When the file cannot be read or lacks the sweep's columns.

    """
    path = out_dir / PARQUET_NAME
    if not path.is_file():
        return []
    _, pq = _pyarrow()
    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as err:
        reason = ' '.join(str(err).split())
        raise SweepError(f'{path} is not readable: {reason}; give a new --out') from err
    missing = [c for c in ('case_id', 'status') if c not in table.column_names]
    if missing:
        raise SweepError(f'{path} has no {", ".join(missing)} column; give a new --out')
    return table.to_pylist()
