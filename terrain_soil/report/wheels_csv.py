"""``wheels.csv``: one row per wheel per step of a run."""

from __future__ import annotations

from pathlib import Path

from terrain_soil.core.results import WHEEL_FIELDS
from terrain_soil.report.log import ResultLog

__all__ = ['CSV_COLUMNS', 'write_wheels_csv']

_FIRST_COLUMNS = (
    'sinkage_m',
    'force_x_n',
    'force_y_n',
    'force_z_n',
    'power_w',
    'power_compaction_w',
    'power_longitudinal_bulldozing_w',
    'power_lateral_bulldozing_w',
    'power_shear_w',
    'energy_j',
)
#: wheels.csv columns after ``time_s`` and ``wheel``.
CSV_COLUMNS = _FIRST_COLUMNS + tuple(f for f in WHEEL_FIELDS if f not in _FIRST_COLUMNS)


def write_wheels_csv(path: str | Path, log: ResultLog) -> Path:
    """
    Write ``wheels.csv``: one row per wheel per step.

    The columns are ``time_s, wheel`` + :data:`CSV_COLUMNS`. Values are written with 9
    significant digits; time with microseconds.
    """
    path = Path(path)
    a = log.arrays()
    order = [WHEEL_FIELDS.index(c) for c in CSV_COLUMNS]
    lines = ['time_s,wheel,' + ','.join(CSV_COLUMNS)]
    for t, table in zip(a['time_s'], a['table']):
        stamp = f'{t:.6f}'
        for name, row in zip(log.wheel_names, table[:, order]):
            lines.append(stamp + ',' + name + ',' + ','.join(f'{v:.9g}' for v in row))
    path.write_text('\n'.join(lines) + '\n')
    return path
