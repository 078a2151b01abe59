"""
The files of a run's output folder: wheels.csv, summary.json and the PNG figures.

Each file is written under a temporary name in its folder and renamed into place
(:func:`replace_atomically`), so that a full disk, a kill or an interrupt leaves the
previous file or none, never half of one.
"""

from __future__ import annotations

from collections.abc import Callable
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.results import MECHANISMS
from terrain_soil.core.terrain_map import TerrainMap
from terrain_soil.report.log import field_of, mechanism_energy_j, POWER_FIELDS, ResultLog
from terrain_soil.report.plots import RUT_MAP_MIN_DEPTH_M
from terrain_soil.report.wheels_csv import write_wheels_csv

__all__ = ['PLOT_NAMES', 'final_rut_columns', 'replace_atomically', 'write_outputs', 'write_plots']

#: The figures of :func:`write_plots`, in the order they are drawn.
PLOT_NAMES = ('sinkage.png', 'power.png', 'energy.png', 'rut_map.png')
# Soil tiles read at once for the rut map (a few MB of columns).
_RUT_TILES_PER_READ = 64


def replace_atomically(path: str | Path, write: Callable[[Path], object]) -> Path:
    """
    Write ``path`` by ``write(temporary)`` and rename it into place.

    The temporary file is in the same folder and keeps the suffix (matplotlib picks
    the format by it); it is removed when ``write`` fails or is interrupted.

    Parameters
    ----------
    path : str or Path
        The file to (re)place.
    write : callable
        Writes a whole file at the path it is given.

    Returns
    -------
    Path
        ``path``.

    """
    path = Path(path)
    tmp = path.with_name(f'.tmp-{os.getpid()}-{path.name}')
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def final_rut_columns(
    model: TerrainModel, unreadable: list[tuple[int, int]] | None = None
) -> dict[str, NDArray]:
    """
    Return the rutted soil columns at the end of a run, relaxed to the model time.

    Only the columns the rut map draws (rut depth of at least 0.1 mm) and only their
    ``x_m``, ``y_m`` and ``rut_depth_m`` are kept; the grid is read a few tiles at a
    time, so that reading it costs little beyond what is returned. The tiles a long
    drive spilled to disk (``grid.resident_radius_m``) are read back a few at a time
    into a scratch grid, so the whole drive is drawn and the model's grid is unchanged;
    with an ``unreadable`` list, a spilled tile whose file does not read back (its folder
    removed meanwhile) is appended to it and left out instead of raising.
    """
    grid = model.grid
    parts: dict[str, list[NDArray]] = {'x_m': [], 'y_m': [], 'rut_depth_m': []}

    def read(source: Any, slots: NDArray) -> None:
        columns = source.columns(
            tiles=slots, now_s=model.time_s, time_constant_s=model.relaxation_time_s
        )
        rutted = columns['rut_depth_m'] >= RUT_MAP_MIN_DEPTH_M
        for name, values in parts.items():
            values.append(columns[name][rutted])

    slots = grid.resident_slots()
    for first in range(0, len(slots), _RUT_TILES_PER_READ):
        read(grid, slots[first:first + _RUT_TILES_PER_READ])
    residency = grid.residency
    if residency is not None:
        scratch, batch = grid.empty_like(), []
        for key, arrays in residency.spilled_tiles(unreadable=unreadable):
            scratch.restore_tile(key, arrays)
            batch.append(key)
            if len(batch) == _RUT_TILES_PER_READ:
                read(scratch, scratch.resident_slots())
                for done in batch:
                    scratch.release_tile(done)
                batch = []
        if batch:
            read(scratch, scratch.resident_slots())
    return {
        name: np.concatenate(values) if values else np.zeros(0) for name, values in parts.items()
    }


def write_outputs(
    out_dir: Path,
    log: ResultLog,
    summary: dict[str, Any],
    model: TerrainModel | None,
    *,
    title: str = '',
    rut_columns: dict[str, NDArray] | None = None,
    resolution_m: float | None = None,
) -> list[Path]:
    """
    Write wheels.csv, summary.json and (with a model or rut columns) the plots.

    Each file is renamed into place once whole (:func:`replace_atomically`). A log
    that streams its wheels.csv into ``out_dir`` already (``log.csv_path``) is closed
    and its file kept as it is.

    Parameters
    ----------
    out_dir : Path
        Existing folder.
    log : ResultLog
        The run; it must keep every row (no ``max_rows``) unless it streams wheels.csv.
    summary : dict
        From :func:`~terrain_soil.report.summary.summarize`.
    model : TerrainModel, optional
        Gives the rut map; without it and without ``rut_columns`` no plots are drawn.
    title : str, default ""
        Figure title prefix.
    rut_columns : dict, optional
        Soil columns for the map when there is no model (the demo's soil-map points).
    resolution_m : float, optional
        Column size of ``rut_columns`` [m].

    Returns
    -------
    list of Path

    Raises
    ------
    ValueError
        When wheels.csv is to be written but the log dropped rows (``max_rows``).

    """
    csv_path = Path(out_dir) / 'wheels.csv'
    if log.csv_path is not None and log.csv_path.resolve() == csv_path.resolve():
        log.close()
        files = [csv_path]
    else:
        files = [replace_atomically(csv_path, lambda p: write_wheels_csv(p, log))]
    text = json.dumps(summary, indent=2, sort_keys=False, allow_nan=False) + '\n'
    files.append(replace_atomically(out_dir / 'summary.json', lambda p: p.write_text(text)))
    terrain_map = None
    unreadable: list[tuple[int, int]] = []
    if model is not None:
        rut_columns = final_rut_columns(model, unreadable)
        resolution_m = model.grid.resolution_m
        codes = model.grid.soil_codes
        terrain_map = None if codes is None else codes.terrain_map
    if rut_columns is not None and resolution_m is not None:
        note = f'; {len(unreadable)} spilled tiles unreadable, not drawn' if unreadable else ''
        files += write_plots(
            out_dir, log, rut_columns, resolution_m, title=title, terrain_map=terrain_map,
            rut_note=note,
        )
    return files


def write_plots(
    out_dir: str | Path,
    log: ResultLog,
    rut_columns: dict[str, NDArray] | None,
    resolution_m: float,
    *,
    title: str = '',
    terrain_map: TerrainMap | None = None,
    rut_note: str = '',
) -> list[Path]:
    """
    Draw sinkage.png, power.png, energy.png and rut_map.png into ``out_dir``.

    Each figure is renamed into place once whole (:func:`replace_atomically`).

    Parameters
    ----------
    out_dir : str or Path
        Existing folder.
    log : ResultLog
        The run: its kept rows are drawn (every k-th step when it dropped rows, as
        the titles then say).
    rut_columns : dict, optional
        Soil columns (``x_m``, ``y_m``, ``rut_depth_m``) for the map.
    resolution_m : float
        Soil column size [m].
    title : str, default ""
        Prefix of the figure titles (e.g. the bag name).
    terrain_map : TerrainMap, optional
        The run's terrain-code map: the rut map draws its code boundaries.
    rut_note : str, default ""
        Appended to the rut map's title (what it leaves out).

    Returns
    -------
    list of Path

    """
    from terrain_soil.report import plots

    out = Path(out_dir)
    a = log.arrays()
    t = a['time_s']
    table = a['table']
    energy = mechanism_energy_j(log)
    power_by_mechanism = {
        m: field_of(table, f).sum(axis=1) for m, f in zip(MECHANISMS, POWER_FIELDS)
    }
    energy_by_mechanism = {m: energy[:, :, k].sum(axis=1) for k, m in enumerate(MECHANISMS)}
    columns = rut_columns or {'x_m': np.zeros(0), 'y_m': np.zeros(0), 'rut_depth_m': np.zeros(0)}
    prefix = f'{title}: ' if title else ''
    # Time series of a log that dropped rows show every k-th step: say so.
    every = f' (1 step in {log.row_stride} drawn)' if log.rows_dropped else ''
    sinkage = field_of(table, 'sinkage_m')
    draw = {
        'sinkage.png': lambda p: plots.plot_eval_sinkage(
            p, t, log.wheel_names, sinkage, title=prefix + 'sinkage per wheel' + every
        ),
        'power.png': lambda p: plots.plot_eval_power(
            p, t, power_by_mechanism, title=prefix + 'vehicle power by mechanism' + every
        ),
        'energy.png': lambda p: plots.plot_eval_energy(
            p, t, energy_by_mechanism, title=prefix + 'cumulative energy' + every
        ),
        'rut_map.png': lambda p: plots.plot_eval_rut_map(
            p,
            columns['x_m'],
            columns['y_m'],
            columns['rut_depth_m'],
            resolution_m,
            a['x_m'],
            a['y_m'],
            title=prefix + 'rut depth and vehicle path' + rut_note,
            terrain_map=terrain_map,
        ),
    }
    return [replace_atomically(out / name, draw[name]) for name in PLOT_NAMES]
