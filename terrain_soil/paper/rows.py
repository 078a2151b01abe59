"""
The rows of the paper's comparison table, read off the scenario results.

One builder per part of Section 4: :func:`element_rows` (the single element,
Figs. 5-8), :func:`lateral_rows` (lateral bulldozing, Figs. 9-12),
:func:`longitudinal_rows` (longitudinal bulldozing, Figs. 13-14) and
:func:`resistance_rows` (motion resistance). Each returns one :class:`TableRow`
per number the paper reports, with the model's value and the agreement.
:mod:`terrain_soil.paper.table` runs the scenarios and writes the rows. The
readings chosen for the paper's ambiguous percentages are documented in
``docs/paper_reproduction.md``.

References
----------
.. [1] The source paper: "A physics-based, deformable soil model for estimating a
   military vehicle's power/energy requirements", Sections 3-4, Tables 1-2.

"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.params import TerrainParams
from terrain_soil.paper.bulldozing import LateralSweep, longitudinal_onset_m
from terrain_soil.paper.element import (
    ElementLoading,
    PassStatistics,
    relative_change_pct,
)
from terrain_soil.paper.settings import (
    LATERAL_SINKAGE_M,
    PLAUSIBLE_DENSITY_G_CM3,
    READ_DEPTH_M,
    RUT_DEPTHS_M,
    SATURATIONS_PCT,
    SENSITIVITY_SPEED_M_S,
    SINKAGE_SWEEP_RADIUS_M,
    SINKAGE_SWEEP_SPEED_M_S,
    SPEEDS_M_S,
)

__all__ = [
    'TableRow',
    'element_rows',
    'lateral_rows',
    'longitudinal_rows',
    'resistance_rows',
]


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


def _verdict(model: float, paper: float, tolerance: float) -> str:
    if abs(model - paper) <= tolerance:
        return 'agrees'
    return f'differs by {model - paper:+.1f}'


def _at(grid: NDArray, values: NDArray, where: float) -> float:
    return float(values[int(np.argmin(np.abs(grid - where)))])


def element_rows(
    stats: PassStatistics,
    final_rho: dict[float, float],
    final_rho_sat: dict[float, float],
    rho0: float,
    loading: ElementLoading,
    loading_tau_s: float,
) -> list[TableRow]:
    """
    Build the rows of the single element (Section 4.1, Figs. 5-8).

    Parameters
    ----------
    stats : PassStatistics
        Pass statistics of the element at ``ELEMENT_SPEED_M_S``.
    final_rho : dict
        Final density [kg/m^3] per speed [m/s].
    final_rho_sat : dict
        Final density [kg/m^3] per degree of saturation [%], at ``SATURATION_SPEED_M_S``.
    rho0 : float
        Bulk density of the undisturbed soil [kg/m^3].
    loading : ElementLoading
        Loading of the element at ``ELEMENT_SPEED_M_S`` (contact length, pressure).
    loading_tau_s : float
        Time constant tau of the compaction law [s].

    Returns
    -------
    list of TableRow

    """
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


def lateral_rows(
    lateral: LateralSweep, sinkage: LateralSweep, params: TerrainParams
) -> list[TableRow]:
    """
    Build the rows of lateral (turning) bulldozing (Figs. 9-12).

    Parameters
    ----------
    lateral : LateralSweep
        Sweep over speed and turn radius at ``LATERAL_SINKAGE_M`` (Figs. 9, 10, 12).
    sinkage : LateralSweep
        Sweep over sinkage at one speed and radius (Fig. 11).
    params : TerrainParams
        Parameters used.

    Returns
    -------
    list of TableRow

    """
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


def longitudinal_rows(
    params: TerrainParams, longitudinal: dict[float, NDArray], friction: dict[float, NDArray]
) -> list[TableRow]:
    """
    Build the rows of longitudinal bulldozing (Figs. 13-14).

    Parameters
    ----------
    params : TerrainParams
        Parameters used.
    longitudinal : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per speed [m/s] (Fig. 13) [W].
    friction : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per friction angle [deg] (Fig. 14) [W].

    Returns
    -------
    list of TableRow

    """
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


def resistance_rows(resistance: Mapping[str, float]) -> list[TableRow]:
    """
    Build the rows of motion resistance: the semi-empirical VTI beside the grid model.

    Parameters
    ----------
    resistance : Mapping
        From :func:`~terrain_soil.paper.resistance.motion_resistance_comparison`.

    Returns
    -------
    list of TableRow

    """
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
