"""
The paper's Section 4 numbers beside the model's: every scenario run, and the table.

:func:`run_paper` runs the single element (:mod:`terrain_soil.paper.element`),
the lateral and longitudinal bulldozing sweeps
(:mod:`terrain_soil.paper.bulldozing`), both as tasks of the sweep executor
(:mod:`terrain_soil.paper.sweeps`), and the motion resistance comparison
(:mod:`terrain_soil.paper.resistance`) at the paper's conditions
(:mod:`terrain_soil.paper.settings`), and reads off one :class:`TableRow` per
number the paper reports with the builders of :mod:`terrain_soil.paper.rows`.
:func:`write_table` writes the rows as markdown (``paper_table.md``) and CSV
(``paper_results.csv``). The readings chosen for the paper's ambiguous
percentages are documented in ``docs/paper_reproduction.md``.

References
----------
.. [1] The source paper: "A physics-based, deformable soil model for estimating a
   military vehicle's power/energy requirements", Sections 3-4, Tables 1-2.

"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import csv
from dataclasses import dataclass
from pathlib import Path

from numpy.typing import NDArray
from terrain_soil.core.params import TerrainParams
from terrain_soil.paper.bulldozing import LateralSweep
from terrain_soil.paper.element import ElementHistory, pass_statistics
from terrain_soil.paper.resistance import motion_resistance_comparison
from terrain_soil.paper.rows import (
    element_rows,
    lateral_rows,
    longitudinal_rows,
    resistance_rows,
    TableRow,
)
from terrain_soil.paper.settings import ELEMENT_SPEED_M_S
from terrain_soil.paper.stress_profile import stress_profiles, StressProfile
from terrain_soil.paper.sweeps import Execution, run_sweeps
from terrain_soil.report.outputs import replace_atomically

__all__ = [
    'PaperResults',
    'RESULTS_FILE',
    'TABLE_FILE',
    'TableRow',
    'markdown_table',
    'run_paper',
    'write_csv',
    'write_table',
]

#: Files written by :func:`write_table`: the markdown table and the same rows as CSV.
TABLE_FILE = 'paper_table.md'
RESULTS_FILE = 'paper_results.csv'


@dataclass(frozen=True)
class PaperResults:
    """
    Everything :func:`run_paper` computes: scenario results and the comparison table.

    Attributes
    ----------
    params : TerrainParams
        Parameters used.
    speed_histories : dict
        Element history per speed [m/s] (Figs. 5-7).
    saturation_histories : dict
        Element history per degree of saturation [%] at 1.5 m/s (Fig. 8).
    lateral : LateralSweep
        Figs. 9, 10 and 12.
    sinkage : LateralSweep
        Fig. 11.
    longitudinal_power_w : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per speed [m/s] (Fig. 13) [W].
    friction_power_w : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per friction angle [deg] (Fig. 14) [W].
    resistance : dict
        :func:`motion_resistance_comparison`.
    rows : list of TableRow
        The comparison table.
    stress_profiles : list of StressProfile
        sigma_z against depth under one tire, beside SoilFlex's (one figure).

    """

    params: TerrainParams
    speed_histories: dict[float, ElementHistory]
    saturation_histories: dict[float, ElementHistory]
    lateral: LateralSweep
    sinkage: LateralSweep
    longitudinal_power_w: dict[float, NDArray]
    friction_power_w: dict[float, NDArray]
    resistance: dict[str, float]
    rows: list[TableRow]
    stress_profiles: list[StressProfile]


def run_paper(
    params: TerrainParams | None = None,
    *,
    progress: Callable[[str], None] = lambda _msg: None,
    serial: bool = True,
    address: str | None = None,
    workers: int | None = None,
) -> PaperResults:
    """
    Run every scenario of the paper's Section 4 and build the comparison table.

    The speed, moisture, radius and friction-angle sweeps run as tasks of the
    sweep executor (:func:`terrain_soil.paper.sweeps.run_sweeps`), in this
    process by default or on Ray; the results are the same to the last digit.

    Parameters
    ----------
    params : TerrainParams, optional
        Defaults to the schema defaults (Stryker on CL soil).
    progress : callable, optional
        Called with a one-line message as each scenario finishes.
    serial : bool, default True
        Run the sweeps' tasks in this process; False runs them as Ray tasks.
    address : str, optional
        Ray cluster address; a local Ray session on 127.0.0.1 when None.
    workers : int, optional
        Parallel tasks of a local Ray session; all cores when None.

    Returns
    -------
    PaperResults

    Raises
    ------
    SweepError
        With ``serial`` False, when Ray is not installed or cannot start.

    """
    params = TerrainParams.from_mapping() if params is None else params
    sweeps = run_sweeps(
        params, Execution(serial, address=address, workers=workers), progress=progress
    )
    speed_histories, saturation_histories = sweeps.speed_histories, sweeps.saturation_histories
    lateral, sinkage = sweeps.lateral, sweeps.sinkage
    longitudinal, friction = sweeps.longitudinal_power_w, sweeps.friction_power_w
    resistance = motion_resistance_comparison(params)
    progress('motion resistance: semi-empirical VTI and the grid model')
    profiles = stress_profiles(params)
    progress('stress against depth under one tire, beside SoilFlex')

    stats = pass_statistics(speed_histories[ELEMENT_SPEED_M_S].passes)
    rows = (
        element_rows(
            stats,
            {v: float(h.final_density_kg_m3) for v, h in speed_histories.items()},
            {s: float(h.final_density_kg_m3) for s, h in saturation_histories.items()},
            params.bulk_density_kg_m3,
            speed_histories[ELEMENT_SPEED_M_S].loading,
            params['soil.time_constant_s'],
        )
        + lateral_rows(lateral, sinkage, params)
        + longitudinal_rows(params, longitudinal, friction)
        + resistance_rows(resistance)
    )
    return PaperResults(
        params,
        speed_histories,
        saturation_histories,
        lateral,
        sinkage,
        longitudinal,
        friction,
        resistance,
        rows,
        profiles,
    )


def markdown_table(rows: Sequence[TableRow]) -> str:
    """
    Format the comparison table as markdown: quantity, paper, model, agreement.

    Parameters
    ----------
    rows : sequence of TableRow
        Rows of the table, in order (:attr:`PaperResults.rows`).

    Returns
    -------
    str

    """
    lines = ['| quantity | paper | model | agreement / why |', '|---|---|---|---|']
    for row in rows:
        unit = '' if row.unit in ('-', '') else f' {row.unit}'
        lines.append(
            f'| {row.quantity} | {row.paper} | {row.model_value:.4g}{unit} | {row.agreement} |'
        )
    return '\n'.join(lines) + '\n'


def write_csv(path: str | Path, rows: Sequence[TableRow]) -> None:
    """
    Write the comparison table as CSV, one line per row and every field of :class:`TableRow`.

    Parameters
    ----------
    path : str or Path
        File to write.
    rows : sequence of TableRow
        Rows of the table, in order (:attr:`PaperResults.rows`).

    Raises
    ------
    OSError
        When the file cannot be written.

    """
    with Path(path).open('w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(
            ['key', 'quantity', 'unit', 'paper', 'paper_value', 'model_value', 'agreement']
        )
        for row in rows:
            writer.writerow(
                [
                    row.key,
                    row.quantity,
                    row.unit,
                    row.paper,
                    '' if row.paper_value is None else f'{row.paper_value:g}',
                    f'{row.model_value:.6g}',
                    row.agreement,
                ]
            )


def write_table(rows: Sequence[TableRow], out_dir: str | Path) -> list[Path]:
    """
    Write the comparison table as markdown (``TABLE_FILE``) and CSV (``RESULTS_FILE``).

    Parameters
    ----------
    rows : sequence of TableRow
        Rows of the table, in order (:attr:`PaperResults.rows`).
    out_dir : str or Path
        Existing directory.

    Returns
    -------
    list of Path
        The two files written.

    Raises
    ------
    OSError
        When a file cannot be written.

    """
    out = Path(out_dir)
    # Each renamed into place once whole, so an older table is never left half overwritten.
    text = markdown_table(rows)
    return [
        replace_atomically(out / TABLE_FILE, lambda path: path.write_text(text)),
        replace_atomically(out / RESULTS_FILE, lambda path: write_csv(path, rows)),
    ]
