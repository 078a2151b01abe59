"""
Figures of terrain_soil, drawn with matplotlib's Agg canvas.

matplotlib is imported inside each function, so importing this module (and
everything that imports it) costs nothing and does not need matplotlib. The
figures are built with :class:`matplotlib.figure.Figure` on a
:class:`~matplotlib.backends.backend_agg.FigureCanvasAgg`, never through
``pyplot``, so no global backend or figure state is touched.

Functions are grouped by the tool that uses them and named after it:
``plot_paper_*`` for :mod:`terrain_soil.paper.figures`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from terrain_soil.core.terrain_map import TerrainMap

__all__ = ['plot_paper_bars', 'plot_paper_lines', 'plot_paper_profiles']

_PAPER_FIGSIZE_IN = (6.4, 4.2)
_PAPER_DPI = 120


def _paper_figure() -> tuple[object, object]:
    """Return a paper-sized figure on an Agg canvas and its one axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=_PAPER_FIGSIZE_IN, dpi=_PAPER_DPI, layout='constrained')
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def plot_paper_lines(
    path: str | Path,
    curves: Sequence[tuple[str, ArrayLike, ArrayLike]],
    *,
    xlabel: str,
    ylabel: str,
    title: str,
    log_y: bool = False,
    event_x: Sequence[float] = (),
    event_label: str = '',
    reference_y: float | None = None,
    reference_label: str = '',
) -> Path:
    """
    Draw one paper figure: labelled curves of y against x, written as a PNG.

    Non-finite y values (a tire that has slid out) leave gaps in their curve.

    Parameters
    ----------
    path : str or Path
        PNG file to write; its directory must exist.
    curves : sequence of (str, array_like, array_like)
        ``(label, x, y)`` for each curve, in legend order.
    xlabel, ylabel, title : str
        Axis labels (with units) and figure title.
    log_y : bool, default False
        Logarithmic y axis (non-positive values are left out).
    event_x : sequence of float, default ()
        x positions of events drawn as thin vertical lines (e.g. tire arrivals).
    event_label : str, default ""
        Legend label of the event lines.
    reference_y : float, optional
        y of a horizontal reference line (e.g. a speed limit).
    reference_label : str, default ""
        Legend label of the reference line.

    Returns
    -------
    Path
        The file written.

    """
    path = Path(path)
    fig, ax = _paper_figure()
    for label, x, y in curves:
        y_plot = np.asarray(y, dtype=float)
        y_plot = np.where(np.isfinite(y_plot), y_plot, np.nan)
        if log_y:
            y_plot = np.where(y_plot > 0.0, y_plot, np.nan)
        ax.plot(np.asarray(x, dtype=float), y_plot, label=label)
    for k, x_event in enumerate(event_x):
        ax.axvline(
            x_event,
            color='0.6',
            lw=0.7,
            ls=':',
            label=event_label if k == 0 and event_label else None,
        )
    if reference_y is not None:
        ax.axhline(reference_y, color='0.3', lw=0.9, ls='--', label=reference_label or None)
    if log_y:
        ax.set_yscale('log')
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which='major', alpha=0.3)
    if ax.get_legend_handles_labels()[1]:
        ax.legend(fontsize=8)
    fig.savefig(path)
    return path


def plot_paper_profiles(
    path: str | Path,
    curves: Sequence[tuple[str, ArrayLike, ArrayLike]],
    references: Sequence[tuple[str, ArrayLike, ArrayLike]],
    *,
    xlabel: str,
    ylabel: str,
    title: str,
) -> Path:
    """
    Draw profiles against depth, depth downward: model curves and reference points.

    Parameters
    ----------
    path : str or Path
        PNG file to write; its directory must exist.
    curves : sequence of (str, array_like, array_like)
        ``(label, value, depth)`` drawn as lines.
    references : sequence of (str, array_like, array_like)
        ``(label, value, depth)`` drawn as markers (e.g. another model's table).
    xlabel, ylabel, title : str
        Axis labels (with units) and figure title.

    Returns
    -------
    Path
        The file written.

    """
    path = Path(path)
    fig, ax = _paper_figure()
    for label, value, depth in curves:
        ax.plot(np.asarray(value, float), np.asarray(depth, float), label=label)
    for marker, (label, value, depth) in zip('os^v', references):
        ax.plot(np.asarray(value, float), np.asarray(depth, float), marker, mfc='none',
                color='k', label=label)
    ax.invert_yaxis()
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which='major', alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(path)
    return path


def plot_paper_bars(
    path: str | Path,
    labels: Sequence[str],
    values: ArrayLike,
    *,
    ylabel: str,
    title: str,
) -> Path:
    """
    Draw a bar chart of a few labelled values, with the value printed on each bar, as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write; its directory must exist.
    labels : sequence of str
        One label per bar (may contain line breaks).
    values : array_like
        Bar heights, same length as ``labels``.
    ylabel, title : str
        y-axis label (with unit) and figure title.

    Returns
    -------
    Path
        The file written.

    """
    path = Path(path)
    heights = np.asarray(values, dtype=float)
    fig, ax = _paper_figure()
    positions = np.arange(len(heights))
    bars = ax.bar(positions, heights, color=[f'C{k}' for k in range(len(heights))])
    ax.bar_label(bars, labels=[f'{h:.3f}' for h in heights], fontsize=8)
    ax.set_xticks(positions, list(labels), fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis='y', alpha=0.3)
    fig.savefig(path)
    return path


# --- terrain-soil-eval and terrain-soil-demo (terrain_soil.bag.evaluate) -------------------
__all__ += [
    'RUT_MAP_MAX_ASPECT',
    'RUT_MAP_MAX_SIDE_PX',
    'RUT_MAP_MIN_DEPTH_M',
    'RutImage',
    'plot_eval_energy',
    'plot_eval_power',
    'plot_eval_rut_map',
    'plot_eval_sinkage',
    'rut_map_image',
    'stretched_axis',
]

_EVAL_FIGSIZE_IN = (7.0, 4.2)
_EVAL_DPI = 110
# PNG text chunks without the matplotlib version, so the bytes depend on the data only.
_EVAL_PNG_METADATA = {'Software': None}
#: Largest side of the rut map's image [px]: a larger map is binned into coarser pixels.
RUT_MAP_MAX_SIDE_PX = 2000
#: Shallowest rut the map draws [m].
RUT_MAP_MIN_DEPTH_M = 1e-4
#: A rut map longer than this times its width is drawn stretched, not to scale [-].
RUT_MAP_MAX_ASPECT = 8.0


def _eval_figure(title: str) -> tuple[object, object]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=_EVAL_FIGSIZE_IN, dpi=_EVAL_DPI, layout='constrained')
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _eval_save(fig: object, path: Path) -> Path:
    fig.savefig(path, metadata=_EVAL_PNG_METADATA)
    return path


def plot_eval_sinkage(
    path: str | Path,
    time_s: ArrayLike,
    wheel_names: Sequence[str],
    sinkage_m: ArrayLike,
    *,
    title: str = 'sinkage per wheel',
) -> Path:
    """
    Sinkage of every wheel over time, as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write.
    time_s : array_like
        Step times, shape (steps,) [s].
    wheel_names : sequence of str
        One name per column of ``sinkage_m``.
    sinkage_m : array_like
        Sinkage, shape (steps, wheels) [m]; drawn in mm.
    title : str
        Figure title.
    terrain_map : TerrainMap, optional
        The run's terrain-code map, for the code boundaries.

    Returns
    -------
    Path

    """
    path = Path(path)
    fig, ax = _eval_figure(title)
    t = np.asarray(time_s, dtype=float)
    z = np.asarray(sinkage_m, dtype=float).reshape(len(t), -1)
    for w, name in enumerate(wheel_names):
        ax.plot(t, 1e3 * z[:, w], lw=1.0, label=name)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('sinkage [mm]')
    if len(wheel_names):
        ax.legend(fontsize=7, ncol=2)
    return _eval_save(fig, path)


def plot_eval_power(
    path: str | Path,
    time_s: ArrayLike,
    power_by_mechanism_w: dict[str, ArrayLike],
    *,
    title: str = 'power by mechanism',
) -> Path:
    """
    Vehicle power into the soil by mechanism over time, stacked, as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write.
    time_s : array_like
        Step times [s].
    power_by_mechanism_w : dict
        ``mechanism -> power`` per step, summed over wheels [W]; drawn in kW.
    title : str
        Figure title.
    terrain_map : TerrainMap, optional
        The run's terrain-code map, for the code boundaries.

    Returns
    -------
    Path

    """
    path = Path(path)
    fig, ax = _eval_figure(title)
    t = np.asarray(time_s, dtype=float)
    labels = [m.replace('_', ' ') for m in power_by_mechanism_w]
    stack = [1e-3 * np.asarray(v, dtype=float) for v in power_by_mechanism_w.values()]
    if len(t) and stack:
        ax.stackplot(t, *stack, labels=labels, alpha=0.85)
        ax.legend(fontsize=8, loc='upper left')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('power [kW]')
    return _eval_save(fig, path)


def plot_eval_energy(
    path: str | Path,
    time_s: ArrayLike,
    energy_by_mechanism_j: dict[str, ArrayLike],
    *,
    title: str = 'cumulative energy',
) -> Path:
    """
    Cumulative vehicle energy into the soil by mechanism and in total, as a PNG.

    Parameters
    ----------
    path : str or Path
        PNG file to write.
    time_s : array_like
        Step times [s].
    energy_by_mechanism_j : dict
        ``mechanism -> cumulative energy`` per step, summed over wheels [J]; drawn in kJ.
    title : str
        Figure title.
    terrain_map : TerrainMap, optional
        The run's terrain-code map, for the code boundaries.

    Returns
    -------
    Path

    """
    path = Path(path)
    fig, ax = _eval_figure(title)
    t = np.asarray(time_s, dtype=float)
    total = np.zeros(len(t))
    for name, values in energy_by_mechanism_j.items():
        e = np.asarray(values, dtype=float)
        total = total + e
        ax.plot(t, 1e-3 * e, lw=1.0, label=name.replace('_', ' '))
    ax.plot(t, 1e-3 * total, color='k', lw=1.6, label='total')
    ax.set_xlabel('time [s]')
    ax.set_ylabel('energy [kJ]')
    ax.legend(fontsize=8, loc='upper left')
    return _eval_save(fig, path)


class RutImage(NamedTuple):
    """The rut map's image: the deepest rut per pixel and where the pixels lie."""

    #: Rut depth per pixel, rows along y (NaN where no column) [mm].
    image_mm: NDArray
    #: Edges (x_min, x_max, y_min, y_max) of the image [m].
    extent_m: tuple[float, float, float, float]
    #: Pixel size: the column size times a power of two [m].
    pixel_m: float


def rut_map_image(
    x_m: ArrayLike,
    y_m: ArrayLike,
    rut_depth_m: ArrayLike,
    resolution_m: float,
    *,
    max_side_px: int = RUT_MAP_MAX_SIDE_PX,
) -> RutImage:
    """
    Bin soil columns into the rut map's image, at most ``max_side_px`` on each side.

    Each pixel holds the deepest rut of the columns in it. The pixel is the column
    size when the columns' bounding box fits the budget (each column its own
    pixel), else the column size doubled until it fits, so that memory follows the
    budget and not the size of the drive.

    Parameters
    ----------
    x_m, y_m : array_like
        Column centres on the soil grid [m].
    rut_depth_m : array_like
        Rut depth of each column [m].
    resolution_m : float
        Column size [m].
    max_side_px : int, default RUT_MAP_MAX_SIDE_PX
        Largest number of pixels along x and along y.

    Returns
    -------
    RutImage
        An empty (0 x 0) image when there are no columns.

    """
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    rut_mm = 1e3 * np.asarray(rut_depth_m, dtype=float)
    if not len(x):
        return RutImage(np.zeros((0, 0)), (0.0, 0.0, 0.0, 0.0), float(resolution_m))
    x0, y0 = x.min(), y.min()
    span = max(round((x.max() - x0) / resolution_m), round((y.max() - y0) / resolution_m))
    shift = 0
    while int(span) >> shift >= max_side_px:
        shift += 1

    def pixel_index(values: NDArray, origin: float) -> NDArray:
        """Pixel of each column along one axis: its column index, shifted by ``shift``."""
        index = values - origin
        index /= resolution_m
        return np.rint(index, out=index).astype(np.int64) >> shift

    ix, iy = pixel_index(x, x0), pixel_index(y, y0)
    nx, ny = int(ix.max()) + 1, int(iy.max()) + 1
    iy *= nx
    iy += ix
    del ix
    image = np.full(ny * nx, np.nan)
    # fmax ignores the NaN of pixels not yet reached: each pixel gets its deepest column.
    np.fmax.at(image, iy, rut_mm)
    pixel_m = resolution_m * 2**shift
    left, bottom = x0 - 0.5 * resolution_m, y0 - 0.5 * resolution_m
    extent = (left, left + nx * pixel_m, bottom, bottom + ny * pixel_m)
    return RutImage(image.reshape(ny, nx), extent, float(pixel_m))


def _draw_code_boundaries(
    ax: object, terrain_map: TerrainMap, bounds: tuple, origin: tuple[float, float]
) -> None:
    """Draw the boundaries between terrain codes within ``bounds`` (left, right, bottom, top)."""
    left, right, bottom, top = bounds
    # The map's pixels, or at most 400 samples a side.
    step = max(terrain_map.resolution_m, (right - left) / 400.0, (top - bottom) / 400.0)
    xs = np.arange(left + 0.5 * step, right, step)
    ys = np.arange(bottom + 0.5 * step, top, step)
    if len(xs) < 2 or len(ys) < 2:
        return
    image = terrain_map.code_at(xs[None, :], ys[:, None]).astype(float)
    codes = np.unique(image)
    if len(codes) < 2:
        return
    ax.contour(
        xs - origin[0],
        ys - origin[1],
        image,
        levels=0.5 * (codes[1:] + codes[:-1]),
        colors='black',
        linewidths=0.8,
        linestyles='dashed',
    )


def plot_eval_rut_map(
    path: str | Path,
    x_m: ArrayLike,
    y_m: ArrayLike,
    rut_depth_m: ArrayLike,
    resolution_m: float,
    path_x_m: ArrayLike,
    path_y_m: ArrayLike,
    *,
    title: str = 'rut depth',
    terrain_map: TerrainMap | None = None,
) -> Path:
    """
    Map of rut depth on the soil columns with the vehicle path drawn over it, as a PNG.

    Coordinates far from the origin (UTM) are drawn relative to a round origin
    given in the axis labels. A large map is binned into coarser pixels
    (:func:`rut_map_image`), whose size the title then gives. With a terrain-code
    map, the boundaries between its codes are drawn as thin dashed black lines.

    Parameters
    ----------
    path : str or Path
        PNG file to write.
    x_m, y_m : array_like
        Column centres on the soil grid [m].
    rut_depth_m : array_like
        Rut depth of each column [m]; drawn in mm.
    resolution_m : float
        Column size [m].
    path_x_m, path_y_m : array_like
        Vehicle base positions per step (NaN where unknown) [m].
    title : str
        Figure title.
    terrain_map : TerrainMap, optional
        The run's terrain-code map, for the code boundaries.

    Returns
    -------
    Path

    """
    path = Path(path)
    fig, ax = _eval_figure(title)
    ax.grid(False)
    px = np.asarray(path_x_m, dtype=float)
    py = np.asarray(path_y_m, dtype=float)
    ok = np.isfinite(px) & np.isfinite(py)
    px, py = px[ok], py[ok]
    if len(px) > 1:
        # After a jump (a pose source taking over) only the final stretch is mapped.
        jumps = np.flatnonzero(np.hypot(np.diff(px), np.diff(py)) > 50.0)
        if len(jumps):
            start = jumps[-1] + 1
            px, py = px[start:], py[start:]
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    rut = np.asarray(rut_depth_m, dtype=float)
    keep = rut >= RUT_MAP_MIN_DEPTH_M
    x, y, rut = x[keep], y[keep], rut[keep]
    if len(px):
        lo_x, hi_x = px.min() - 3.0, px.max() + 3.0
        lo_y, hi_y = py.min() - 3.0, py.max() + 3.0
        inside = (x >= lo_x) & (x <= hi_x) & (y >= lo_y) & (y <= hi_y)
        x, y, rut = x[inside], y[inside], rut[inside]
    ref_pts = px if len(px) else x
    ref_pts_y = py if len(py) else y
    ox = (
        1000.0 * np.floor(ref_pts.min() / 1000.0)
        if len(ref_pts) and abs(ref_pts.min()) > 1e4
        else 0.0
    )
    oy = (
        1000.0 * np.floor(ref_pts_y.min() / 1000.0)
        if len(ref_pts_y) and abs(ref_pts_y.min()) > 1e4
        else 0.0
    )
    if len(x):
        rut_image = rut_map_image(x, y, rut, resolution_m)
        if rut_image.pixel_m > resolution_m:
            ax.set_title(
                f'{title} (deepest rut per {rut_image.pixel_m:g} m pixel)', fontsize=10
            )
        left, right, bottom, top = rut_image.extent_m
        im = ax.imshow(
            rut_image.image_mm,
            origin='lower',
            extent=(left - ox, right - ox, bottom - oy, top - oy),
            cmap='viridis',
            interpolation='nearest',
        )
        fig.colorbar(im, ax=ax, label='rut depth [mm]', shrink=0.9)
    if terrain_map is not None and (len(x) or len(px)):
        bounds = rut_image.extent_m if len(x) else (lo_x, hi_x, lo_y, hi_y)
        _draw_code_boundaries(ax, terrain_map, bounds, (ox, oy))
    if len(px):
        ax.plot(px - ox, py - oy, color='tab:red', lw=0.8, label='vehicle path')
        ax.plot(px[:1] - ox, py[:1] - oy, 'o', color='tab:red', ms=4, label='start')
        ax.legend(fontsize=8, loc='upper right')
    ax.set_xlabel('x [m]' if ox == 0.0 else f'x - {ox:.0f} [m]')
    ax.set_ylabel('y [m]' if oy == 0.0 else f'y - {oy:.0f} [m]')
    x_lo, x_hi = ax.get_xlim()
    y_lo, y_hi = ax.get_ylim()
    short = stretched_axis(abs(x_hi - x_lo), abs(y_hi - y_lo))
    if short is None:
        ax.set_aspect('equal')
    else:
        # A long straight drive at one scale would be a sliver: stretch the short side.
        ax.set_aspect('auto')
        ax.set_title(f'{ax.get_title()}; {short} stretched, not to scale', fontsize=10)
    return _eval_save(fig, path)


def stretched_axis(span_x_m: float, span_y_m: float) -> str | None:
    """
    Say which axis of a rut map to stretch: 'x' or 'y', or None to draw it to scale.

    A map more than :data:`RUT_MAP_MAX_ASPECT` times as long as it is wide (a long
    straight drive) would be a sliver at one scale; its short side is stretched.
    """
    short, long = sorted((span_x_m, span_y_m))
    if not short > 0.0 or long <= RUT_MAP_MAX_ASPECT * short:
        return None
    return 'y' if span_y_m < span_x_m else 'x'
