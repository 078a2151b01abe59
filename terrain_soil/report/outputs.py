"""The files of a run's output folder: wheels.csv, summary.json and the PNG figures."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.results import MECHANISMS
from terrain_soil.report.log import field_of, mechanism_energy_j, POWER_FIELDS, ResultLog
from terrain_soil.report.wheels_csv import write_wheels_csv

__all__ = ['final_rut_columns', 'write_outputs', 'write_plots']


def final_rut_columns(model: TerrainModel) -> dict[str, NDArray]:
    """Return the soil columns at the end of a run, relaxed to the model time."""
    return model.grid.columns(
        now_s=model.time_s, time_constant_s=model.params['soil.time_constant_s']
    )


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

    Parameters
    ----------
    out_dir : Path
        Existing folder.
    log : ResultLog
        Every step.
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

    """
    files = [write_wheels_csv(out_dir / 'wheels.csv', log)]
    summary_path = out_dir / 'summary.json'
    summary_path.write_text(json.dumps(summary, indent=2, sort_keys=False, allow_nan=False) + '\n')
    files.append(summary_path)
    if model is not None:
        rut_columns = final_rut_columns(model)
        resolution_m = model.grid.resolution_m
    if rut_columns is not None and resolution_m is not None:
        files += write_plots(out_dir, log, rut_columns, resolution_m, title=title)
    return files


def write_plots(
    out_dir: str | Path,
    log: ResultLog,
    rut_columns: dict[str, NDArray] | None,
    resolution_m: float,
    *,
    title: str = '',
) -> list[Path]:
    """
    Draw sinkage.png, power.png, energy.png and rut_map.png into ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Existing folder.
    log : ResultLog
        Every step.
    rut_columns : dict, optional
        Soil columns (``x_m``, ``y_m``, ``rut_depth_m``) for the map.
    resolution_m : float
        Soil column size [m].
    title : str, default ""
        Prefix of the figure titles (e.g. the bag name).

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
    return [
        plots.plot_eval_sinkage(
            out / 'sinkage.png',
            t,
            log.wheel_names,
            field_of(table, 'sinkage_m'),
            title=prefix + 'sinkage per wheel',
        ),
        plots.plot_eval_power(
            out / 'power.png', t, power_by_mechanism, title=prefix + 'vehicle power by mechanism'
        ),
        plots.plot_eval_energy(
            out / 'energy.png', t, energy_by_mechanism, title=prefix + 'cumulative energy'
        ),
        plots.plot_eval_rut_map(
            out / 'rut_map.png',
            columns['x_m'],
            columns['y_m'],
            columns['rut_depth_m'],
            resolution_m,
            a['x_m'],
            a['y_m'],
            title=prefix + 'rut depth and vehicle path',
        ),
    ]
