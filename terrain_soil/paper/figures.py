"""
The paper's figures, redrawn from the model: one PNG per figure of Section 4.

Each figure is drawn by :mod:`terrain_soil.report.plots` (which alone imports
matplotlib, lazily) from a :class:`~terrain_soil.paper.table.PaperResults`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from terrain_soil.paper.bulldozing import longitudinal_onset_m
from terrain_soil.paper.element import ELEMENT_DEPTH_M, ElementHistory
from terrain_soil.paper.resistance import RESISTANCE_SPEED_M_S
from terrain_soil.paper.settings import (
    ELEMENT_SPEED_M_S,
    LATERAL_SINKAGE_M,
    RUT_DEPTHS_M,
    SATURATION_SPEED_M_S,
    SENSITIVITY_SPEED_M_S,
    SINKAGE_SWEEP_RADIUS_M,
    SINKAGE_SWEEP_SPEED_M_S,
    SPEEDS_M_S,
)
from terrain_soil.paper.stress_profile import SOILFLEX_DEPTHS_M, SOILFLEX_SIGMA_Z_KPA
from terrain_soil.paper.table import PaperResults
from terrain_soil.report.outputs import replace_atomically

__all__ = ['FIGURE_FILES', 'figure_drawers', 'write_figures']

#: PNG files written by :func:`write_figures`, one per figure.
FIGURE_FILES = (
    'fig05_density.png',
    'fig06_power.png',
    'fig07_speed.png',
    'fig08_saturation.png',
    'fig09_lateral_displacement.png',
    'fig10_lateral_power.png',
    'fig11_displacement_vs_sinkage.png',
    'fig12_max_speed.png',
    'fig13_longitudinal_bulldozing.png',
    'fig14_friction_angle.png',
    'fig_vti_comparison.png',
    'fig_stress_depth_soilflex.png',
)


def figure_drawers(results: PaperResults) -> dict[str, Callable[[Path], Path]]:
    """
    One drawing function per figure file, keyed as :data:`FIGURE_FILES`.

    Parameters
    ----------
    results : PaperResults
        From :func:`~terrain_soil.paper.table.run_paper`.

    Returns
    -------
    dict
        File name -> function drawing that figure to a path and returning it.

    """
    from terrain_soil.report import plots

    p = results.params
    h3 = results.speed_histories[ELEMENT_SPEED_M_S]
    lat = results.lateral
    depth_cm = 100.0 * RUT_DEPTHS_M
    depth_soilflex_cm = 100.0 * np.array(SOILFLEX_DEPTHS_M)

    def density_curves(histories: Mapping[float, ElementHistory], fmt: str):
        return [
            (fmt.format(k), h.loading.time_s, h.density_kg_m3 / 1e3) for k, h in histories.items()
        ]

    def speed_label(v: float) -> str:
        return f'{v:g} m/s'

    return {
        'fig05_density.png': lambda path: plots.plot_paper_lines(
            path,
            [(speed_label(ELEMENT_SPEED_M_S), h3.loading.time_s, h3.density_kg_m3 / 1e3)],
            xlabel='time [s]',
            ylabel='bulk density [g/cm$^3$]',
            title=f'Fig. 5: element {100 * ELEMENT_DEPTH_M:g} cm deep under the four tires of '
            f'one side, {ELEMENT_SPEED_M_S:g} m/s',
            event_x=h3.loading.arrival_s,
            event_label='tire above the element',
        ),
        'fig06_power.png': lambda path: plots.plot_paper_lines(
            path,
            [(speed_label(ELEMENT_SPEED_M_S), h3.loading.time_s, h3.power_w)],
            xlabel='time [s]',
            ylabel='power [W]',
            title=f'Fig. 6: power compacting the 1 cm$^3$ element, {ELEMENT_SPEED_M_S:g} m/s',
            event_x=h3.loading.arrival_s,
            event_label='tire above the element',
        ),
        'fig07_speed.png': lambda path: plots.plot_paper_lines(
            path,
            density_curves(results.speed_histories, '{:g} m/s'),
            xlabel='time [s]',
            ylabel='bulk density [g/cm$^3$]',
            title='Fig. 7: element density at three travel speeds',
        ),
        'fig08_saturation.png': lambda path: plots.plot_paper_lines(
            path,
            density_curves(results.saturation_histories, 'S = {:g} %'),
            xlabel='time [s]',
            ylabel='bulk density [g/cm$^3$]',
            title=f'Fig. 8: element density at three degrees of saturation, '
            f'{SATURATION_SPEED_M_S:g} m/s',
        ),
        'fig09_lateral_displacement.png': lambda path: plots.plot_paper_lines(
            path,
            [
                (speed_label(v), lat.turn_radius_m, 1e3 * lat.displacement_m[k])
                for k, v in enumerate(lat.speed_m_s)
            ],
            xlabel='turning radius [m]',
            ylabel='lateral displacement [mm]',
            log_y=True,
            title=f'Fig. 9: lateral soil displacement of one tire, sinkage {LATERAL_SINKAGE_M} m '
            '(gaps: slide-out)',
        ),
        'fig10_lateral_power.png': lambda path: plots.plot_paper_lines(
            path,
            [
                (speed_label(v), lat.turn_radius_m, lat.power_w[k])
                for k, v in enumerate(lat.speed_m_s)
            ],
            xlabel='turning radius [m]',
            ylabel='lateral power [W]',
            log_y=True,
            title=f'Fig. 10: lateral power of one tire, sinkage {LATERAL_SINKAGE_M} m',
        ),
        'fig11_displacement_vs_sinkage.png': lambda path: plots.plot_paper_lines(
            path,
            [
                (
                    f'{SINKAGE_SWEEP_SPEED_M_S:g} m/s, R = {SINKAGE_SWEEP_RADIUS_M:g} m',
                    100.0 * results.sinkage.sinkage_m,
                    1e3 * results.sinkage.displacement_m[0],
                )
            ],
            xlabel='sinkage (rut depth) [cm]',
            ylabel='lateral displacement [mm]',
            title='Fig. 11: lateral displacement against sinkage',
        ),
        'fig12_max_speed.png': lambda path: plots.plot_paper_lines(
            path,
            [(f'sinkage {LATERAL_SINKAGE_M} m', lat.turn_radius_m, lat.max_speed_m_s)],
            xlabel='turning radius [m]',
            ylabel='maximum speed [m/s]',
            title='Fig. 12: speed at which the tires slide out',
            reference_y=p['vehicle.max_speed_m_s'],
            reference_label='vehicle top speed',
        ),
        'fig13_longitudinal_bulldozing.png': lambda path: plots.plot_paper_lines(
            path,
            [
                (speed_label(v), depth_cm, results.longitudinal_power_w[v] / 1e3)
                for v in SPEEDS_M_S
            ],
            xlabel='rut depth [cm]',
            ylabel='power [kW]',
            title='Fig. 13: longitudinal bulldozing power of one tire',
            event_x=[100.0 * longitudinal_onset_m(p)],
            event_label='onset',
        ),
        'fig14_friction_angle.png': lambda path: plots.plot_paper_lines(
            path,
            [
                (f'phi = {phi:g} deg', depth_cm, results.friction_power_w[phi] / 1e3)
                for phi in sorted(results.friction_power_w)
            ],
            xlabel='rut depth [cm]',
            ylabel='power [kW]',
            title=f'Fig. 14: longitudinal bulldozing power, c = {p["soil.cohesion_kpa"]:g} kPa, '
            f'{SENSITIVITY_SPEED_M_S:g} m/s',
        ),
        'fig_vti_comparison.png': lambda path: plots.plot_paper_bars(
            path,
            [
                'Wismer-Luth\n1.2/C_n + 0.04',
                'Brixius',
                'grid model\nfirst axle',
                'grid model\nall wheels',
            ],
            [
                results.resistance['wismer_luth_resistance_ratio'],
                results.resistance['brixius_resistance_ratio'],
                results.resistance['model_front_resistance_ratio'],
                results.resistance['model_mean_resistance_ratio'],
            ],
            ylabel='motion resistance / wheel load [-]',
            title=f'Motion resistance of one tire, RCI {p["soil.rci_kpa"]:g} kPa, '
            f'{RESISTANCE_SPEED_M_S:g} m/s',
        ),
        'fig_stress_depth_soilflex.png': lambda path: plots.plot_paper_profiles(
            path,
            [
                (prof.label, prof.sigma_z_pa / 1e3, 100.0 * prof.depth_m)
                for prof in results.stress_profiles
            ],
            [
                (f'SoilFlex (Keller 2005), nu = {nu:g}', values, depth_soilflex_cm)
                for nu, values in SOILFLEX_SIGMA_Z_KPA.items()
            ],
            xlabel='vertical stress sigma_z under the tire centre [kPa]',
            ylabel='depth below the surface [cm]',
            title=f'Stress under one tire ({p.wheel_load_n / 1e3:.3g} kN), model and SoilFlex',
        ),
    }


def write_figures(
    results: PaperResults,
    out_dir: str | Path,
    *,
    progress: Callable[[str], None] = lambda _msg: None,
) -> list[Path]:
    """
    Draw every figure into a directory, one PNG each.

    Parameters
    ----------
    results : PaperResults
        From :func:`~terrain_soil.paper.table.run_paper`.
    out_dir : str or Path
        Existing directory.
    progress : callable, optional
        Called with a one-line message per file written.

    Returns
    -------
    list of Path
        Files written, in :data:`FIGURE_FILES` order.

    Raises
    ------
    OSError
        When a file cannot be written.

    """
    out = Path(out_dir)
    written = []
    for name, draw in figure_drawers(results).items():
        # Renamed into place once whole: an interrupted run never leaves half a figure.
        written.append(replace_atomically(out / name, draw))
        progress(f'wrote {name}')
    return written
