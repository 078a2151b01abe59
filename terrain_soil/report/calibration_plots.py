"""
Figures of ``terrain-soil-calibrate``: measured and fitted series, and their residuals.

matplotlib is imported inside the function, so importing this module costs nothing;
the figure is drawn on an Agg canvas without ``pyplot``, and the PNG carries no
matplotlib version, so its bytes depend on the data only.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

__all__ = ['QUANTITY_AXES', 'plot_calibration_series']

#: wheels.csv column -> (axis label, factor from the column's unit to the label's).
QUANTITY_AXES = {
    'sinkage_m': ('sinkage [mm]', 1e3),
    'power_w': ('power [kW]', 1e-3),
    'force_x_n': ('longitudinal force [kN]', 1e-3),
}
_FIGSIZE_IN = (7.0, 6.0)
_DPI = 110
_PNG_METADATA = {'Software': None}


def plot_calibration_series(
    path: str | Path,
    quantity: str,
    time_s: ArrayLike,
    wheel_index: ArrayLike,
    wheel_names: Sequence[str],
    measured: ArrayLike,
    fitted: ArrayLike,
    *,
    start: ArrayLike | None = None,
    title: str = '',
) -> Path:
    """
    Draw one quantity's measured and fitted series per wheel, and the residuals, as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write.
    quantity : str
        wheels.csv column, a key of :data:`QUANTITY_AXES`.
    time_s : array_like
        Time of each measured row [s].
    wheel_index : array_like of int
        Wheel of each row, an index into ``wheel_names``.
    wheel_names : sequence of str
        Names of the wheels.
    measured, fitted : array_like
        Measured value and the fitted model's value of each row, in the unit of
        ``quantity`` (drawn in the unit of its axis label).
    start : array_like, optional
        The model's value of each row at the start values, drawn dashed.
    title : str, default ""
        Figure title.

    Returns
    -------
    Path

    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    label, factor = QUANTITY_AXES[quantity]
    t = np.asarray(time_s, dtype=float)
    w = np.asarray(wheel_index, dtype=int)
    y = factor * np.asarray(measured, dtype=float)
    f = factor * np.asarray(fitted, dtype=float)
    s = None if start is None else factor * np.asarray(start, dtype=float)
    fig = Figure(figsize=_FIGSIZE_IN, dpi=_DPI, layout='constrained')
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(2.0, 1.0))
    default_title = f'{quantity}: measured (dots), fitted (lines)' + (
        '' if s is None else ', start (dashed)'
    )
    top.set_title(title or default_title, fontsize=10)
    for k, name in enumerate(wheel_names):
        rows = np.flatnonzero(w == k)
        if not len(rows):
            continue
        rows = rows[np.argsort(t[rows], kind='stable')]
        colour = f'C{k % 10}'
        top.plot(t[rows], y[rows], '.', ms=2.0, color=colour, alpha=0.6)
        top.plot(t[rows], f[rows], '-', lw=1.0, color=colour, label=name)
        if s is not None:
            top.plot(t[rows], s[rows], '--', lw=0.7, color=colour, alpha=0.5)
        bottom.plot(t[rows], f[rows] - y[rows], '-', lw=0.8, color=colour)
    top.set_ylabel(label)
    if len(wheel_names):
        top.legend(fontsize=7, ncol=2)
    bottom.axhline(0.0, color='k', lw=0.6)
    bottom.set_ylabel(f'fitted - measured\n{label}', fontsize=9)
    bottom.set_xlabel('time [s]')
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, metadata=_PNG_METADATA)
    return path
