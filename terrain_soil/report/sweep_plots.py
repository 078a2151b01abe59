"""
Figures of a parameter sweep (``terrain-soil-sweep``), drawn with matplotlib's Agg canvas.

In the style of the paper's figures (:mod:`terrain_soil.report.plots`): a
:class:`~matplotlib.figure.Figure` on a ``FigureCanvasAgg``, never ``pyplot``, and
matplotlib imported inside the functions only. The rows are the sweep's results
(one mapping per case with the varied values in columns named by the parameter,
``drive``, ``status``, ``energy_per_distance_j_m`` and ``max_sinkage_m``).

- ``sweep_axes.png``: small multiples, one column per varied axis, energy per
  metre (top) and maximum sinkage (bottom) against it: a line per value of the
  other grid axes (and per drive), points for random draws;
- ``sweep_heatmap.png``: with exactly two grid axes, energy per metre over both,
  one panel per drive (averaged over the random draws).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ['AXES_FILE', 'HEATMAP_FILE', 'plot_sweep', 'plot_sweep_axes', 'plot_sweep_heatmap']

AXES_FILE = 'sweep_axes.png'
HEATMAP_FILE = 'sweep_heatmap.png'

_DPI = 110
_PANEL_IN = (3.4, 2.6)
_MAX_LINES = 8
# PNG text chunks without the matplotlib version, so the bytes depend on the data only.
_PNG_METADATA = {'Software': None}
_METRICS = (
    ('energy_per_distance_j_m', 'energy per metre [kJ/m]', 1e-3),
    ('max_sinkage_m', 'max sinkage [mm]', 1e3),
)


def _ok(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r.get('status') == 'ok']


def _value(row: Mapping[str, Any], name: str, scale: float) -> float:
    value = row.get(name)
    return np.nan if value is None else scale * float(value)


def _pair(name: str, value: Any) -> str:
    if name == 'drive':
        return str(value)
    short = name.split('.')[-1]
    return f'{short}={value:g}' if isinstance(value, float) else f'{short}={value}'


def _label(key: tuple[Any, ...], names: Sequence[str]) -> str:
    return ', '.join(_pair(n, v) for n, v in zip(names, key))


def plot_sweep_axes(
    path: str | Path,
    rows: Sequence[Mapping[str, Any]],
    *,
    grid_axes: Sequence[str],
    sample_axes: Sequence[str] = (),
) -> Path:
    """
    Draw each varied axis against energy per metre and max sinkage, as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write; its directory must exist.
    rows : sequence of Mapping
        The sweep's results; failed cases are left out.
    grid_axes : sequence of str
        Axes of the grid: one line per combination of the other grid axes and drive,
        through the mean over the random draws.
    sample_axes : sequence of str, default ()
        Axes of the random draws: one point per case.

    Returns
    -------
    Path
        The file written.

    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    ok = _ok(rows)
    axes = [*grid_axes, *sample_axes]
    several_drives = len({r['drive'] for r in ok}) > 1
    fig = Figure(
        figsize=(max(_PANEL_IN[0] * len(axes), 5.0), _PANEL_IN[1] * len(_METRICS)),
        dpi=_DPI,
        layout='constrained',
    )
    FigureCanvasAgg(fig)
    panels = fig.subplots(len(_METRICS), len(axes), squeeze=False, sharex='col')
    for j, axis in enumerate(axes):
        others = [a for a in grid_axes if a != axis] + (['drive'] if several_drives else [])
        groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
        for r in ok:
            groups.setdefault(tuple(r[o] for o in others), []).append(r)
        for i, (metric, ylabel, scale) in enumerate(_METRICS):
            ax = panels[i][j]
            for k, (key, members) in enumerate(sorted(groups.items(), key=lambda g: str(g[0]))):
                label = _label(key, others) if others and k < _MAX_LINES else None
                if axis in sample_axes:
                    x = [float(r[axis]) for r in members]
                    y = [_value(r, metric, scale) for r in members]
                    ax.plot(x, y, 'o', ms=3.5, alpha=0.8, color=f'C{k % 10}', label=label)
                    continue
                xs = sorted({r[axis] for r in members})
                y = [
                    np.nanmean([_value(r, metric, scale) for r in members if r[axis] == x])
                    for x in xs
                ]
                ax.plot(xs, y, 'o-', ms=4, lw=1.2, color=f'C{k % 10}', label=label)
            ax.grid(True, which='major', alpha=0.3)
            if j == 0:
                ax.set_ylabel(ylabel)
            if i == len(_METRICS) - 1:
                ax.set_xlabel(axis)
            if i == 0 and ax.get_legend_handles_labels()[1]:
                ax.legend(fontsize=7)
    fig.suptitle('sweep: energy per metre and sinkage by parameter', fontsize=10)
    fig.savefig(path, metadata=_PNG_METADATA)
    return path


def plot_sweep_heatmap(
    path: str | Path,
    rows: Sequence[Mapping[str, Any]],
    *,
    x_axis: str,
    y_axis: str,
    metric: str = 'energy_per_distance_j_m',
) -> Path:
    """
    Draw a heat map of energy per metre over two grid axes, one panel per drive, as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write; its directory must exist.
    rows : sequence of Mapping
        The sweep's results; failed cases are left out (blank cells).
    x_axis, y_axis : str
        The two grid axes (columns of the rows).
    metric : str, default "energy_per_distance_j_m"
        Column drawn, in J/m; shown in kJ/m and written in each cell.

    Returns
    -------
    Path
        The file written.

    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    ok = _ok(rows)
    drives = sorted({r['drive'] for r in rows})
    xs = sorted({r[x_axis] for r in rows})
    ys = sorted({r[y_axis] for r in rows})
    fig = Figure(figsize=(4.6 * len(drives), 3.8), dpi=_DPI, layout='constrained')
    FigureCanvasAgg(fig)
    panels = fig.subplots(1, len(drives), squeeze=False)[0]
    for ax, drive in zip(panels, drives):
        z = np.full((len(ys), len(xs)), np.nan)
        for iy, yv in enumerate(ys):
            for ix, xv in enumerate(xs):
                cell = [
                    _value(r, metric, 1e-3)
                    for r in ok
                    if r['drive'] == drive and r[x_axis] == xv and r[y_axis] == yv
                ]
                if cell and np.isfinite(cell).any():
                    z[iy, ix] = np.nanmean(cell)
        image = ax.imshow(z, origin='lower', aspect='auto', cmap='viridis')
        for iy in range(len(ys)):
            for ix in range(len(xs)):
                if np.isfinite(z[iy, ix]):
                    # Dark text on the bright end of the colour map, white on the dark end.
                    r, g, b, _ = image.cmap(image.norm(z[iy, ix]))
                    shade = 'k' if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else 'w'
                    ax.text(
                        ix,
                        iy,
                        f'{z[iy, ix]:.3g}',
                        ha='center',
                        va='center',
                        fontsize=8,
                        color=shade,
                    )
        ax.set_xticks(range(len(xs)), [f'{v:g}' for v in xs], fontsize=8)
        ax.set_yticks(range(len(ys)), [f'{v:g}' for v in ys], fontsize=8)
        ax.set_xlabel(x_axis)
        ax.set_ylabel(y_axis)
        ax.set_title(drive, fontsize=10)
        fig.colorbar(image, ax=ax, label='energy per metre [kJ/m]')
    fig.savefig(path, metadata=_PNG_METADATA)
    return path


def plot_sweep(
    out_dir: str | Path,
    rows: Sequence[Mapping[str, Any]],
    *,
    grid_axes: Sequence[str],
    sample_axes: Sequence[str] = (),
) -> list[Path]:
    """
    Draw the figures of a sweep into its folder.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's folder.
    rows : sequence of Mapping
        The sweep's results.
    grid_axes, sample_axes : sequence of str
        Varied parameters of the grid and of the random draws.

    Returns
    -------
    list of Path
        :data:`AXES_FILE`, and :data:`HEATMAP_FILE` for two grid axes of numbers.

    """
    out = Path(out_dir)
    if not _ok(rows) or not (grid_axes or sample_axes):
        return []
    numeric = all(isinstance(r[a], (int, float)) for r in rows for a in [*grid_axes, *sample_axes])
    if not numeric:
        return []
    files = [plot_sweep_axes(out / AXES_FILE, rows, grid_axes=grid_axes, sample_axes=sample_axes)]
    if len(grid_axes) == 2:
        files.append(
            plot_sweep_heatmap(out / HEATMAP_FILE, rows, x_axis=grid_axes[1], y_axis=grid_axes[0])
        )
    return files
