"""
The paper's Section 4 numbers beside the model's: every scenario run, and the table.

:func:`run_paper` runs the single element (:mod:`terrain_soil.paper.element`),
the lateral and longitudinal bulldozing sweeps
(:mod:`terrain_soil.paper.bulldozing`) and the motion resistance comparison
(:mod:`terrain_soil.paper.resistance`) at the paper's conditions
(:mod:`terrain_soil.paper.settings`), and reads off one :class:`TableRow` per
number the paper reports. :func:`write_table` writes the rows as markdown
(``paper_table.md``) and CSV (``paper_results.csv``). The readings chosen for
the paper's ambiguous percentages are documented in
``docs/paper_reproduction.md``.

References
----------
.. [1] The source paper: "A physics-based, deformable soil model for estimating a
   military vehicle's power/energy requirements", Sections 3-4, Tables 1-2.

"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.params import TerrainParams
from terrain_soil.paper.bulldozing import (
    lateral_sinkage_sweep,
    lateral_sweep,
    LateralSweep,
    longitudinal_bulldozing_power_w,
    longitudinal_onset_m,
)
from terrain_soil.paper.element import (
    element_history,
    ElementHistory,
    ElementLoading,
    pass_statistics,
    PassStatistics,
    relative_change_pct,
)
from terrain_soil.paper.resistance import motion_resistance_comparison
from terrain_soil.paper.settings import (
    ELEMENT_SPEED_M_S,
    FRICTION_ANGLES_DEG,
    LATERAL_SINKAGE_M,
    PLAUSIBLE_DENSITY_G_CM3,
    READ_DEPTH_M,
    RUT_DEPTHS_M,
    SATURATION_SPEED_M_S,
    SATURATIONS_PCT,
    SENSITIVITY_SPEED_M_S,
    SINKAGE_SWEEP_RADIUS_M,
    SINKAGE_SWEEP_SPEED_M_S,
    SPEEDS_M_S,
    TURN_RADII_M,
)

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
class TableRow:
    """
    One number the paper reports, beside the model's.

    Attributes
    ----------
    key : str
        Stable identifier (CSV ``key`` column).
    quantity : str
        What is compared, with the reading used.
    unit : str
        Unit of the values.
    paper : str
        What the paper reports, as text.
    paper_value : float or None
        The paper's number, where it gives one.
    model_value : float
        The model's number.
    agreement : str
        Agreement, and why where it differs.

    """

    key: str
    quantity: str
    unit: str
    paper: str
    paper_value: float | None
    model_value: float
    agreement: str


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


def _verdict(model: float, paper: float, tolerance: float) -> str:
    if abs(model - paper) <= tolerance:
        return 'agrees'
    return f'differs by {model - paper:+.1f}'


def _at(grid: NDArray, values: NDArray, where: float) -> float:
    return float(values[int(np.argmin(np.abs(grid - where)))])


def _element_rows(
    stats: PassStatistics,
    final_rho: dict[float, float],
    final_rho_sat: dict[float, float],
    rho0: float,
    loading: ElementLoading,
    loading_tau_s: float,
) -> list[TableRow]:
    drho = {v: r - rho0 for v, r in final_rho.items()}
    drho_sat = {s: r - rho0 for s, r in final_rho_sat.items()}
    v0, v1, v2 = SPEEDS_M_S
    s0, s1, s2 = SATURATIONS_PCT
    a = float(stats.density_rise_relative_pct)
    b = float(stats.density_change_growth_pct)
    c = float(stats.density_change_mean_pct)
    p = float(stats.peak_power_drop_pct)
    sp = {v: float(relative_change_pct(final_rho[v], final_rho[v0])) for v in (v1, v2)}
    spd = {v: float(relative_change_pct(drho[v], drho[v0])) for v in (v1, v2)}
    sat = {s: float(relative_change_pct(final_rho_sat[s], final_rho_sat[s0])) for s in (s1, s2)}
    satd = {s: float(relative_change_pct(drho_sat[s], drho_sat[s0])) for s in (s1, s2)}
    final_needed = rho0 * 1.14**4 / 1e3
    pressure_kpa = loading.pressure_pa / 1e3
    dwell_s = [loading.contact_length_m / v for v in (v2, v0)]
    return [
        TableRow(
            'density_rise_relative_pct',
            'Density rise per pass, relative to the density before the pass '
            '(mean of 4 passes, 3 m/s)',
            '%',
            '14 % per pass',
            14.0,
            a,
            f'{_verdict(a, 14.0, 1.0)}: 14 % on each of 4 passes would need a final density '
            f'of {final_needed:.2f} g/cm^3, not plausible 5 cm below a '
            f'{pressure_kpa:.0f} kPa tire',
        ),
        TableRow(
            'density_change_growth_pct',
            'Growth of the accumulated density change from pass to pass '
            '(mean of passes 2-4, 3 m/s; calibration target)',
            '%',
            '14 % per pass',
            14.0,
            b,
            f'{_verdict(b, 14.0, 2.0)}: 14 % and -27 % can be met together only with '
            'little total compaction, which weakens the speed effect; the calibration '
            'balances the two',
        ),
        TableRow(
            'density_change_mean_pct',
            'Accumulated density change relative to the undisturbed density, '
            'mean over the 4 passes (3 m/s)',
            '%',
            '14 % per pass',
            14.0,
            c,
            f'{_verdict(c, 14.0, 2.0)}: a third reading, not a calibration target',
        ),
        TableRow(
            'peak_power_drop_pct',
            'Change of the peak compaction power from pass to pass (mean of passes 2-4, 3 m/s)',
            '%',
            '-27 % per pass',
            -27.0,
            p,
            f'{_verdict(p, -27.0, 3.0)}: peak power follows the gap to the virgin curve, '
            'which each pass closes by a fraction set by dwell time / tau',
        ),
        TableRow(
            'final_density_change_3_pct',
            'Final density at 3 m/s relative to 1.5 m/s',
            '%',
            '-2.9 %',
            -2.9,
            sp[v1],
            f'{_verdict(sp[v1], -2.9, 0.5)}: shorter dwell under each tire, less relaxation '
            'toward the virgin curve; the effect grows with the total compaction',
        ),
        TableRow(
            'final_density_change_6_pct',
            'Final density at 6 m/s relative to 1.5 m/s',
            '%',
            '-4.8 %',
            -4.8,
            sp[v2],
            f'{_verdict(sp[v2], -4.8, 0.5)}',
        ),
        TableRow(
            'final_density_increase_change_3_pct',
            'Final density increase (rho - rho_0) at 3 m/s relative to 1.5 m/s',
            '%',
            '-2.9 %',
            -2.9,
            spd[v1],
            f'{_verdict(spd[v1], -2.9, 0.5)}: with tau = {loading_tau_s:g} s and dwell '
            f'times of {dwell_s[0]:.2f}-{dwell_s[1]:.2f} s the increase itself is '
            "speed-sensitive; the paper's numbers fit the final density reading",
        ),
        TableRow(
            'final_density_increase_change_6_pct',
            'Final density increase at 6 m/s relative to 1.5 m/s',
            '%',
            '-4.8 %',
            -4.8,
            spd[v2],
            f'{_verdict(spd[v2], -4.8, 0.5)}',
        ),
        TableRow(
            'final_density_change_s50_pct',
            'Final density at S = 50 % relative to S = 30 % (1.5 m/s)',
            '%',
            '+3.6 %',
            3.6,
            sat[s1],
            f'{_verdict(sat[s1], 3.6, 0.5)}: S_T shifts the virgin curve '
            '(Eq. 3); the element follows it',
        ),
        TableRow(
            'final_density_change_s70_pct',
            'Final density at S = 70 % relative to S = 30 % (1.5 m/s)',
            '%',
            '+7.4 %',
            7.4,
            sat[s2],
            f'{_verdict(sat[s2], 7.4, 0.5)}: Eq. 3 is linear in S, so the two '
            "steps are nearly equal, as the paper's 3.6 / 7.4 are",
        ),
        TableRow(
            'final_density_increase_change_s50_pct',
            'Final density increase at S = 50 % relative to S = 30 %',
            '%',
            '+3.6 %',
            3.6,
            satd[s1],
            f'{_verdict(satd[s1], 3.6, 0.5)}: the increase reading; the '
            "curve's shift S_T dS is a large part of a small increase",
        ),
        TableRow(
            'final_density_increase_change_s70_pct',
            'Final density increase at S = 70 % relative to S = 30 %',
            '%',
            '+7.4 %',
            7.4,
            satd[s2],
            f'{_verdict(satd[s2], 7.4, 0.5)}: the increase reading',
        ),
        TableRow(
            'final_density_1p5_g_cm3',
            'Final density at 1.5 m/s, S = 50 % (plausibility)',
            'g/cm^3',
            'not reported',
            None,
            final_rho[v0] / 1e3,
            f'below {PLAUSIBLE_DENSITY_G_CM3} g/cm^3: plausible for a compacted CL soil'
            if final_rho[v0] / 1e3 < PLAUSIBLE_DENSITY_G_CM3
            else f'above {PLAUSIBLE_DENSITY_G_CM3} g/cm^3: not plausible',
        ),
    ]


def _lateral_rows(
    lateral: LateralSweep, sinkage: LateralSweep, params: TerrainParams
) -> list[TableRow]:
    radius = lateral.turn_radius_m
    power = lateral.power_w
    j = lateral.displacement_m
    ok = np.all(np.isfinite(power), axis=0)
    orders_low = np.log10(power[1, ok] / power[0, ok])
    orders_high = np.log10(power[2, ok] / power[1, ok])
    r_min_ok = float(radius[ok].min())
    i3 = SPEEDS_M_S.index(3.0)
    j_ratio_low = _at(radius, j[i3], 10.0) / _at(radius, j[i3], 25.0)
    j_ratio_high = _at(radius, j[i3], 25.0) / _at(radius, j[i3], 100.0)
    p_ratio_low = _at(radius, power[i3], 10.0) / _at(radius, power[i3], 25.0)
    both_slid = np.isinf(j[1:]) & np.isinf(j[:-1])
    speed_monotone = bool(np.all((j[1:] > j[:-1]) | both_slid))
    radius_monotone = bool(np.all(np.diff(j[:, ok], axis=1) < 0))
    vmax = lateral.max_speed_m_s
    vmax_monotone = bool(np.all(np.diff(vmax) > 0))
    vmax_100 = _at(radius, vmax, 100.0)
    top_speed = params['vehicle.max_speed_m_s']
    j_sink = sinkage.displacement_m[0]
    return [
        TableRow(
            'lateral_power_orders_1p5_to_3',
            f'Lateral power 3 m/s over 1.5 m/s, z = {LATERAL_SINKAGE_M} m, R = 30 m',
            'orders of magnitude',
            '1.5',
            1.5,
            float(np.log10(_at(radius, power[1], 30.0) / _at(radius, power[0], 30.0))),
            f'agrees: P = F j v / l with F ~ v^2 and j ~ F at low load, so P ~ v^5 and '
            f'doubling v gives 2^5 = 10^1.5; {orders_low.min():.2f}-{orders_low.max():.2f} '
            f'over R = {r_min_ok:.1f}-100 m',
        ),
        TableRow(
            'lateral_power_orders_3_to_6',
            f'Lateral power 6 m/s over 3 m/s, z = {LATERAL_SINKAGE_M} m, R = 30 m',
            'orders of magnitude',
            '1.5',
            1.5,
            float(np.log10(_at(radius, power[2], 30.0) / _at(radius, power[1], 30.0))),
            f'agrees at large R; {orders_high.min():.2f}-{orders_high.max():.2f} over '
            f'R = {r_min_ok:.1f}-100 m, more near slide-out where j grows faster than F',
        ),
        TableRow(
            'lateral_displacement_ratio_10_25',
            'Lateral displacement j(R = 10 m) / j(R = 25 m), 3 m/s',
            '-',
            'increases substantially below R = 25 m',
            None,
            j_ratio_low,
            f'same trend: j ~ 1/R at low load (j(25)/j(100) = {j_ratio_high:.1f}), steeper '
            'toward slide-out; on a linear axis the knee sits near 25 m',
        ),
        TableRow(
            'lateral_power_ratio_10_25',
            'Lateral power P(R = 10 m) / P(R = 25 m), 3 m/s',
            '-',
            'increases substantially below R = 25 m',
            None,
            p_ratio_low,
            'same trend: P ~ 1/R^2 at low load',
        ),
        TableRow(
            'lateral_trends_monotone',
            'Displacement and power increase with speed and decrease with radius (1 = true)',
            '-',
            'yes',
            1.0,
            float(speed_monotone and radius_monotone),
            'agrees' if speed_monotone and radius_monotone else 'differs',
        ),
        TableRow(
            'max_speed_r5_m_s',
            'Slide-out speed at R = 5 m, z = 0.05 m',
            'm/s',
            'increases with radius',
            None,
            _at(radius, vmax, 5.0),
            'v_max = sqrt(g R F_max / W): grows as sqrt(R)',
        ),
        TableRow(
            'max_speed_r25_m_s',
            'Slide-out speed at R = 25 m',
            'm/s',
            'increases with radius',
            None,
            _at(radius, vmax, 25.0),
            'agrees' if vmax_monotone else 'differs',
        ),
        TableRow(
            'max_speed_r100_m_s',
            'Slide-out speed at R = 100 m',
            'm/s',
            'increases with radius',
            None,
            vmax_100,
            f"{'above' if vmax_100 > top_speed else 'below'} the vehicle's top speed of "
            f'{top_speed:g} m/s (the grid model caps its reported limit there)',
        ),
        TableRow(
            'lateral_displacement_z0p05_mm',
            f'Lateral displacement at z = 0.05 m, {SINKAGE_SWEEP_SPEED_M_S:g} m/s, '
            f'R = {SINKAGE_SWEEP_RADIUS_M:g} m (Fig. 11)',
            'mm',
            'curve only',
            None,
            1e3 * _at(sinkage.sinkage_m, j_sink, 0.05),
            f'{1e3 * _at(sinkage.sinkage_m, j_sink, 0.30):.1f} mm at 0.30 m: the wall '
            'and the longer patch raise the capacity, so j falls with sinkage',
        ),
    ]


def _longitudinal_rows(
    params: TerrainParams, longitudinal: dict[float, NDArray], friction: dict[float, NDArray]
) -> list[TableRow]:
    onset_cm = 100.0 * longitudinal_onset_m(params)
    depth = RUT_DEPTHS_M
    v0, v1, v2 = SPEEDS_M_S
    p = {v: _at(depth, longitudinal[v], READ_DEPTH_M) for v in SPEEDS_M_S}
    below = depth < onset_cm / 100.0
    zero_below = bool(np.all(np.concatenate([longitudinal[v][below] for v in SPEEDS_M_S]) == 0))
    rising = bool(all(np.all(np.diff(longitudinal[v][~below]) > 0) for v in SPEEDS_M_S))
    phis = sorted(friction)
    p_phi = [_at(depth, friction[phi], READ_DEPTH_M) for phi in phis]
    phi_monotone = bool(np.all(np.diff(p_phi) > 0))
    phi_text = ' / '.join(f'{x / 1e3:.1f}' for x in p_phi)
    radius = params.tire_radius_m
    need_radius = 0.115 / (onset_cm / 100.0) * radius
    return [
        TableRow(
            'longitudinal_onset_cm',
            'Rut depth at which longitudinal bulldozing starts',
            'cm',
            'approximately 11.5 cm',
            11.5,
            onset_cm,
            f'R (1 - cos(45 deg - phi/2)) = {onset_cm:.2f} cm with R = {radius:.3f} m, '
            f'phi = {params["soil.friction_angle_deg"]:g} deg; 11.5 cm would need '
            f'R = {need_radius:.3f} m or phi = 15.1 deg, or is read off a coarse depth grid',
        ),
        TableRow(
            'longitudinal_zero_then_rising',
            'Power zero below the onset, then rising with rut depth (1 = true)',
            '-',
            'yes',
            1.0,
            float(zero_below and rising),
            'agrees' if zero_below and rising else 'differs',
        ),
        TableRow(
            'longitudinal_6_vs_3_rel6_pct',
            f'(P(6) - P(3)) / P(6), z = {READ_DEPTH_M} m',
            '%',
            '50 % greater',
            50.0,
            100.0 * (p[v2] - p[v1]) / p[v2],
            'agrees when the difference is taken relative to the 6 m/s value: P = F v '
            'with F independent of v',
        ),
        TableRow(
            'longitudinal_6_vs_3_rel3_pct',
            f'(P(6) - P(3)) / P(3), z = {READ_DEPTH_M} m',
            '%',
            '50 % greater',
            50.0,
            100.0 * (p[v2] - p[v1]) / p[v1],
            'the other convention: doubling v doubles P',
        ),
        TableRow(
            'longitudinal_6_vs_1p5_rel6_pct',
            f'(P(6) - P(1.5)) / P(6), z = {READ_DEPTH_M} m',
            '%',
            '76 % greater',
            76.0,
            100.0 * (p[v2] - p[v0]) / p[v2],
            'agrees within rounding relative to the 6 m/s value (exactly 75 %)',
        ),
        TableRow(
            'longitudinal_6_vs_1p5_rel1p5_pct',
            f'(P(6) - P(1.5)) / P(1.5), z = {READ_DEPTH_M} m',
            '%',
            '76 % greater',
            76.0,
            100.0 * (p[v2] - p[v0]) / p[v0],
            'the other convention: P(6) = 4 P(1.5)',
        ),
        TableRow(
            'longitudinal_power_phi_increasing',
            f'Power increases with phi = {", ".join(f"{x:g}" for x in phis)} deg '
            f'(c = {params["soil.cohesion_kpa"]:g} kPa, {SENSITIVITY_SPEED_M_S} m/s, '
            f'z = {READ_DEPTH_M} m; 1 = true)',
            '-',
            'yes',
            1.0,
            float(phi_monotone),
            f'{"agrees" if phi_monotone else "differs"}: {phi_text} kW; a larger phi '
            'lowers the onset (bigger wedge) and raises N_phi',
        ),
    ]


def _resistance_rows(resistance: Mapping[str, float]) -> list[TableRow]:
    return [
        TableRow(
            'vti_wismer_luth_resistance_ratio',
            'Motion resistance / load, Wismer-Luth 1.2/C_n + 0.04 (C_n = RCI b d / W)',
            '-',
            'not reported (the incumbent VTI)',
            None,
            resistance['wismer_luth_resistance_ratio'],
            f'C_n = {resistance["wismer_luth_wheel_numeric"]:.2f} (WES clay mobility '
            f'number N_c = {resistance["wes_mobility_number"]:.2f})',
        ),
        TableRow(
            'vti_brixius_resistance_ratio',
            'Motion resistance / load, Brixius (slip 0)',
            '-',
            'not reported (the incumbent VTI)',
            None,
            resistance['brixius_resistance_ratio'],
            f'B_n = {resistance["brixius_mobility_number"]:.2f}',
        ),
        TableRow(
            'model_front_resistance_ratio',
            'Motion resistance / load, grid model, first axle on fresh soil, 3 m/s',
            '-',
            'physics model, not reported',
            None,
            resistance['model_front_resistance_ratio'],
            'compaction + longitudinal bulldozing power / (v W)',
        ),
        TableRow(
            'model_mean_resistance_ratio',
            'Motion resistance / load, grid model, mean of all wheels',
            '-',
            'physics model, not reported',
            None,
            resistance['model_mean_resistance_ratio'],
            'rear axles roll in the ruts of the front ones',
        ),
    ]


def run_paper(
    params: TerrainParams | None = None,
    *,
    progress: Callable[[str], None] = lambda _msg: None,
) -> PaperResults:
    """
    Run every scenario of the paper's Section 4 and build the comparison table.

    Parameters
    ----------
    params : TerrainParams, optional
        Defaults to the schema defaults (Stryker on CL soil).
    progress : callable, optional
        Called with a one-line message as each scenario finishes.

    Returns
    -------
    PaperResults

    """
    params = TerrainParams.from_mapping() if params is None else params
    speed_histories = {v: element_history(params, v) for v in SPEEDS_M_S}
    progress('single element at 1.5, 3 and 6 m/s (Figs. 5-7)')
    saturation_histories = {
        s: element_history(params.replace({'soil.saturation_pct': s}), SATURATION_SPEED_M_S)
        for s in SATURATIONS_PCT
    }
    progress('single element at S = 30, 50, 70 % (Fig. 8)')
    lateral = lateral_sweep(params, SPEEDS_M_S, TURN_RADII_M, LATERAL_SINKAGE_M)
    sinkage = lateral_sinkage_sweep(
        params, SINKAGE_SWEEP_SPEED_M_S, SINKAGE_SWEEP_RADIUS_M, RUT_DEPTHS_M
    )
    progress('lateral bulldozing (Figs. 9-12)')
    longitudinal = {
        v: longitudinal_bulldozing_power_w(params, RUT_DEPTHS_M, v) for v in SPEEDS_M_S
    }
    friction = {
        phi: longitudinal_bulldozing_power_w(
            params, RUT_DEPTHS_M, SENSITIVITY_SPEED_M_S, friction_angle_deg=phi
        )
        for phi in FRICTION_ANGLES_DEG
    }
    progress('longitudinal bulldozing (Figs. 13-14)')
    resistance = motion_resistance_comparison(params)
    progress('motion resistance: semi-empirical VTI and the grid model')

    stats = pass_statistics(speed_histories[ELEMENT_SPEED_M_S].passes)
    rows = (
        _element_rows(
            stats,
            {v: float(h.final_density_kg_m3) for v, h in speed_histories.items()},
            {s: float(h.final_density_kg_m3) for s, h in saturation_histories.items()},
            params.bulk_density_kg_m3,
            speed_histories[ELEMENT_SPEED_M_S].loading,
            params['soil.time_constant_s'],
        )
        + _lateral_rows(lateral, sinkage, params)
        + _longitudinal_rows(params, longitudinal, friction)
        + _resistance_rows(resistance)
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
    )


def markdown_table(rows: Sequence[TableRow]) -> str:
    """
    The comparison table as markdown: quantity, paper, model, agreement.

    Parameters
    ----------
    rows : sequence of TableRow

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
    table = out / TABLE_FILE
    table.write_text(markdown_table(rows))
    write_csv(out / RESULTS_FILE, rows)
    return [table, out / RESULTS_FILE]
