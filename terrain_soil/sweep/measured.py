"""
The measured series of a calibration: a CSV in the layout of ``wheels.csv``, checked.

:func:`read_measured` reads ``time_s``, ``wheel`` and any of :data:`QUANTITIES` and
refuses, in one line, what a fit cannot use; :func:`residual_scales` gives the scale
that divides each quantity's residuals, and :func:`series_at` interpolates a model
run at the measured times. ``time_s`` counts from the bag's first input message, as in
``wheels.csv`` (:mod:`terrain_soil.report.wheels_csv`).
"""

from __future__ import annotations

from collections.abc import Sequence
import csv
from dataclasses import dataclass
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from terrain_soil.report.log import field_of, ResultLog
from terrain_soil.sweep.errors import SweepError

__all__ = [
    'CalibrationError',
    'Measured',
    'QUANTITIES',
    'SCALE_METHODS',
    'read_measured',
    'residual_scales',
    'series_at',
]

#: The wheels.csv columns a calibration can fit to.
QUANTITIES = ('sinkage_m', 'power_w', 'force_x_n')
#: How the residuals of a quantity are scaled: name -> what fit.json says about it.
SCALE_METHODS = {
    'std': 'standard deviation of the measured values of the quantity',
    'mad': '1.4826 x median absolute deviation of the measured values of the quantity '
    '(the standard deviation where that is zero)',
}


class CalibrationError(SweepError):
    """A measured CSV, fit name or drive a calibration cannot use; the message says why."""


@dataclass(frozen=True)
class Measured:
    """
    The measured series of a drive, one entry per CSV row.

    Attributes
    ----------
    path : Path
        The CSV file.
    time_s : ndarray
        Time of each row, from the bag's first input message (as in wheels.csv) [s].
    wheel_index : ndarray of int
        Index of each row's wheel in ``vehicle.wheel_names``.
    wheel_names : tuple of str
        ``vehicle.wheel_names`` of the parameters.
    values : dict
        Quantity -> measured value of each row, in the unit of its name.

    """

    path: Path
    time_s: NDArray
    wheel_index: NDArray
    wheel_names: tuple[str, ...]
    values: dict[str, NDArray]

    @property
    def quantities(self) -> tuple[str, ...]:
        """Return the measured quantities, in :data:`QUANTITIES` order."""
        return tuple(self.values)

    @property
    def rows(self) -> int:
        """Return the number of measured rows."""
        return len(self.time_s)


def read_measured(
    path: str | Path,
    wheel_names: Sequence[str],
    *,
    quantities: Sequence[str] | None = None,
) -> Measured:
    """
    Read and check a CSV of measured series (the columns of ``wheels.csv``).

    Parameters
    ----------
    path : str or Path
        CSV with a header row: ``time_s`` [s], ``wheel`` and at least one of
        :data:`QUANTITIES`; other columns are ignored.
    wheel_names : sequence of str
        ``vehicle.wheel_names`` of the parameters; every row's wheel must be one.
    quantities : sequence of str, optional
        Fit to these columns only; every one of :data:`QUANTITIES` the file has
        when omitted.

    Returns
    -------
    Measured

    Raises
    ------
    CalibrationError
        For a missing or unreadable file, a missing column, an unknown wheel, a value
        that is not a finite number, or no data rows; the message names the line.

    """
    path = Path(path)
    try:
        with path.open(newline='') as stream:
            lines = list(csv.reader(stream))
    except FileNotFoundError as err:
        raise CalibrationError(f'measured CSV {path} does not exist') from err
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        reason = ' '.join(str(err).split())
        raise CalibrationError(f'measured CSV {path} is not readable: {reason}') from err
    if not lines:
        raise CalibrationError(f'measured CSV {path} is empty; it needs a header row')
    header = [h.strip() for h in lines[0]]
    for column in ('time_s', 'wheel'):
        if column not in header:
            raise CalibrationError(
                f'measured CSV {path} has no {column} column; its header is {",".join(header)}'
            )
    if quantities is None:
        wanted = [q for q in QUANTITIES if q in header]
        if not wanted:
            raise CalibrationError(
                f'measured CSV {path} has none of the columns {", ".join(QUANTITIES)}; '
                'give at least one measured quantity'
            )
    else:
        wanted = list(quantities)
        for q in wanted:
            if q not in QUANTITIES:
                raise CalibrationError(f'cannot fit to {q!r}; choose from {", ".join(QUANTITIES)}')
            if q not in header:
                raise CalibrationError(f'measured CSV {path} has no {q} column')
        wanted = [q for q in QUANTITIES if q in wanted]
    known = {name: k for k, name in enumerate(wheel_names)}
    i_time, i_wheel = header.index('time_s'), header.index('wheel')
    i_values = [header.index(q) for q in wanted]
    times: list[float] = []
    wheels: list[int] = []
    table: list[list[float]] = []
    for line_no, row in enumerate(lines[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise CalibrationError(
                f'{path} line {line_no} has {len(row)} fields, the header {len(header)}'
            )
        wheel = row[i_wheel].strip()
        if wheel not in known:
            raise CalibrationError(
                f'{path} line {line_no}: wheel {wheel!r} is not in vehicle.wheel_names of '
                f'the parameters ({", ".join(wheel_names)})'
            )
        numbers = []
        for column, i in zip(['time_s', *wanted], [i_time, *i_values]):
            numbers.append(_finite(row[i], f'{path} line {line_no}: {column}'))
        times.append(numbers[0])
        wheels.append(known[wheel])
        table.append(numbers[1:])
    if not times:
        raise CalibrationError(f'measured CSV {path} has a header but no data rows')
    values = np.asarray(table, dtype=float).reshape(len(times), len(wanted))
    return Measured(
        path,
        np.asarray(times, dtype=float),
        np.asarray(wheels, dtype=np.intp),
        tuple(wheel_names),
        {q: values[:, k] for k, q in enumerate(wanted)},
    )


def _finite(text: str, where: str) -> float:
    """Return a CSV cell as a finite number, or refuse it naming ``where``."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise CalibrationError(f'{where} = {text.strip()!r} is not a finite number')
    return value


def residual_scales(measured: Measured, *, method: str = 'std') -> dict[str, float]:
    """
    Return the scale that divides the residuals of each quantity.

    Parameters
    ----------
    measured : Measured
        The measured series.
    method : {"std", "mad"}
        The standard deviation of each quantity's measured values, or 1.4826 times
        their median absolute deviation (a robust scale; the standard deviation
        where it is zero). See :data:`SCALE_METHODS`.

    Returns
    -------
    dict
        Quantity -> scale, in the unit of the quantity.

    Raises
    ------
    CalibrationError
        For an unknown method, or a quantity whose measured values are all equal
        (its residuals cannot be scaled).

    """
    if method not in SCALE_METHODS:
        raise CalibrationError(
            f'unknown residual scale {method!r}; choose from {", ".join(SCALE_METHODS)}'
        )
    scales = {}
    for q, y in measured.values.items():
        scale = float(np.std(y))
        if method == 'mad':
            mad = 1.4826 * float(np.median(np.abs(y - np.median(y))))
            scale = mad if mad > 0.0 else scale
        if not scale > 0.0:
            raise CalibrationError(
                f'{q} in {measured.path} is constant ({y[0]:g}); it cannot weigh the fit, '
                'drop the column or pass --quantities'
            )
        scales[q] = scale
    return scales


def series_at(
    log: ResultLog, time_s: NDArray, wheel_index: NDArray, quantities: Sequence[str]
) -> dict[str, NDArray]:
    """
    Interpolate a run's wheel series linearly at measured times.

    Parameters
    ----------
    log : ResultLog
        The model's run (``time_s`` from the bag's first input message) [s].
    time_s : ndarray
        Measured times [s].
    wheel_index : ndarray of int
        Wheel of each measured time, an index into ``log.wheel_names``.
    quantities : sequence of str
        wheels.csv columns to interpolate.

    Returns
    -------
    dict
        Quantity -> model value at each measured time.

    Raises
    ------
    CalibrationError
        When a measured time lies outside the run by more than half a model step.

    """
    a = log.arrays()
    t = a['time_s']
    step = float(t[1] - t[0]) if len(t) > 1 else 0.0
    lo, hi = float(np.min(time_s)), float(np.max(time_s))
    if lo < t[0] - 0.5 * step - 1e-9 or hi > t[-1] + 0.5 * step + 1e-9:
        raise CalibrationError(
            f'the measured time_s spans {lo:.3f}-{hi:.3f} s, the evaluation of the bag only '
            f'{t[0]:.3f}-{t[-1]:.3f} s; time_s counts from the first input message of the '
            'bag, as in wheels.csv'
        )
    out = {}
    for q in quantities:
        column = field_of(a['table'], q)
        y = np.empty(len(time_s))
        for w in np.unique(wheel_index):
            rows = wheel_index == w
            y[rows] = np.interp(time_s[rows], t, column[:, w])
        out[q] = y
    return out
