"""
Calibration of the four free parameters against the paper's single-element results.

A coarse grid search (:func:`calibrate`) of the tire deflection and the
compression index, preconsolidation stress and saturation slope of Eq. 3,
none of which the paper gives, against its Section 4.1 numbers, one task of the
sweep executor per deflection (:func:`deflection_candidates`), with its
CSV writer and one-line summary for ``terrain-soil-paper OUT --calibrate``.
The box and the result are documented in ``docs/paper_reproduction.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import csv
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from terrain_soil.core.model import compaction_law
from terrain_soil.core.params import KG_M3_PER_G_CM3, PA_PER_KPA, TerrainParams
from terrain_soil.paper.element import (
    element_passes,
    ElementPasses,
    pass_statistics,
    relative_change_pct,
)
from terrain_soil.paper.settings import (
    ELEMENT_SPEED_M_S,
    PLAUSIBLE_DENSITY_G_CM3,
    SATURATION_SPEED_M_S,
    SATURATIONS_PCT,
    SPEEDS_M_S,
)
from terrain_soil.paper.sweeps import Execution, run_checked

__all__ = [
    'CALIBRATION_FILE',
    'CALIBRATION_TARGETS_PCT',
    'CalibrationCandidate',
    'RISE_RATIO_LIMIT',
    'calibrate',
    'deflection_candidates',
    'describe_candidate',
    'write_calibration',
]

#: The calibration keeps only parameter sets whose density rise per pass shrinks by at
#: least 5 % from pass to pass at every speed: the paper's trend, with a visible margin [-].
RISE_RATIO_LIMIT = 0.95
#: CSV of every candidate, written by ``terrain-soil-paper OUT --calibrate``.
CALIBRATION_FILE = 'calibration.csv'

#: Single-element results of the paper (Section 4.1) the calibration aims at, in the
#: readings of docs/paper_reproduction.md [%].
CALIBRATION_TARGETS_PCT = {
    'density_change_growth_pct': 14.0,
    'peak_power_drop_pct': -27.0,
    'final_density_change_3_pct': -2.9,
    'final_density_change_6_pct': -4.8,
    'final_density_change_s50_pct': 3.6,
    'final_density_change_s70_pct': 7.4,
}


@dataclass(frozen=True)
class CalibrationCandidate:
    """
    One parameter set of the calibration search and its single-element results.

    Attributes
    ----------
    tire_deflection_m : float
        ``vehicle.tire_deflection_m`` [m].
    compression_index_g_cm3 : float
        ``soil.compression_index_g_cm3`` [g/cm^3].
    preconsolidation_stress_kpa : float
        ``soil.preconsolidation_stress_kpa`` [kPa].
    saturation_slope_g_cm3 : float
        ``soil.saturation_slope_g_cm3`` [g/cm^3].
    score : float
        Sum of squared relative misses of :data:`CALIBRATION_TARGETS_PCT`; ``inf``
        where a final density exceeds the plausible limit [-].
    metrics_pct : dict
        The model's value of each target, plus ``density_rise_relative_pct`` [%].
    max_final_density_g_cm3 : float
        Largest final density of the speed and saturation runs [g/cm^3].
    largest_rise_ratio : float
        Largest ratio of a pass's density rise to the previous one's, over the
        three speeds [-].

    """

    tire_deflection_m: float
    compression_index_g_cm3: float
    preconsolidation_stress_kpa: float
    saturation_slope_g_cm3: float
    score: float
    metrics_pct: dict[str, float]
    max_final_density_g_cm3: float
    largest_rise_ratio: float

    def as_params(self) -> dict[str, float]:
        """Return the candidate as schema parameter values."""
        return {
            'vehicle.tire_deflection_m': self.tire_deflection_m,
            'soil.compression_index_g_cm3': self.compression_index_g_cm3,
            'soil.preconsolidation_stress_kpa': self.preconsolidation_stress_kpa,
            'soil.saturation_slope_g_cm3': self.saturation_slope_g_cm3,
        }


def calibrate(
    params: TerrainParams | None = None,
    *,
    deflections_m: Sequence[float] = (0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.10, 0.12),
    compression_indices_g_cm3: Sequence[float] = (0.10, 0.125, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40),
    preconsolidation_stresses_kpa: Sequence[float] = (
        5.0,
        10.0,
        15.0,
        20.0,
        25.0,
        35.0,
        50.0,
        75.0,
        100.0,
    ),
    saturation_slopes_g_cm3: Sequence[float] = tuple(np.round(np.arange(0.05, 0.505, 0.01), 2)),
    targets_pct: Mapping[str, float] = CALIBRATION_TARGETS_PCT,
    max_density_g_cm3: float = PLAUSIBLE_DENSITY_G_CM3,
    rise_ratio_limit: float = RISE_RATIO_LIMIT,
    serial: bool = True,
    address: str | None = None,
    workers: int | None = None,
) -> list[CalibrationCandidate]:
    """
    Search a coarse grid of the four free parameters against the paper's Section 4.1 numbers.

    The free parameters (not in the paper) are the tire deflection, which sets
    the contact length and pressure, and the compression index, preconsolidation
    stress and saturation slope of Eq. 3. For each deflection the element is
    integrated once per speed and saturation with the law's constants as arrays
    over the other three. The score is the sum over the targets of
    ``(model / paper - 1)^2``. Candidates score ``inf`` where the largest final
    density exceeds ``max_density_g_cm3``, or where at some speed the density
    rise of a pass is more than ``rise_ratio_limit`` times the previous one's
    (the paper's trend of a rise decreasing pass by pass). Each deflection is
    one task of the sweep executor (:func:`deflection_candidates`), run in this
    process by default or on Ray, with the same result.

    Parameters
    ----------
    params : TerrainParams, optional
        Everything else; defaults to the schema defaults.
    deflections_m : sequence of float
        Grid of ``vehicle.tire_deflection_m`` [m].
    compression_indices_g_cm3 : sequence of float
        Grid of ``soil.compression_index_g_cm3`` [g/cm^3].
    preconsolidation_stresses_kpa : sequence of float
        Grid of ``soil.preconsolidation_stress_kpa`` [kPa].
    saturation_slopes_g_cm3 : sequence of float
        Grid of ``soil.saturation_slope_g_cm3`` [g/cm^3].
    targets_pct : Mapping, default CALIBRATION_TARGETS_PCT
        Paper values of the targets [%].
    max_density_g_cm3 : float, default 1.9
        Plausibility limit of the final density [g/cm^3].
    rise_ratio_limit : float, default 0.95
        Largest accepted ratio of a pass's density rise to the previous one's [-].
    serial : bool, default True
        Run the tasks in this process; False runs them as Ray tasks.
    address : str, optional
        Ray cluster address; a local Ray session on 127.0.0.1 when None.
    workers : int, optional
        Parallel tasks of a local Ray session; all cores when None.

    Returns
    -------
    list of CalibrationCandidate
        Every grid point, best (lowest score) first.

    Raises
    ------
    SweepError
        With ``serial`` False, when Ray is not installed or cannot start.

    """
    params = TerrainParams.from_mapping() if params is None else params
    grids = {
        'compression_indices_g_cm3': [float(c) for c in compression_indices_g_cm3],
        'preconsolidation_stresses_kpa': [float(sk) for sk in preconsolidation_stresses_kpa],
        'saturation_slopes_g_cm3': [float(st) for st in saturation_slopes_g_cm3],
    }
    tasks = [
        {
            'params': dict(params.values),
            'deflection_m': float(deflection),
            **grids,
            'targets_pct': dict(targets_pct),
            'max_density_g_cm3': max_density_g_cm3,
            'rise_ratio_limit': rise_ratio_limit,
        }
        for deflection in deflections_m
    ]
    execution = Execution(serial, address=address, workers=workers)
    candidates = [
        CalibrationCandidate(**plain)
        for plains in run_checked(deflection_candidates, tasks, execution)
        for plain in plains
    ]
    candidates.sort(key=lambda cand: cand.score)
    return candidates


def deflection_candidates(
    params: Mapping[str, Any],
    deflection_m: float,
    compression_indices_g_cm3: Sequence[float],
    preconsolidation_stresses_kpa: Sequence[float],
    saturation_slopes_g_cm3: Sequence[float],
    targets_pct: Mapping[str, float],
    max_density_g_cm3: float,
    rise_ratio_limit: float,
) -> list[dict[str, Any]]:
    """
    Score every grid point of the search at one tire deflection (one task of :func:`calibrate`).

    Parameters
    ----------
    params : Mapping
        Flat ``name -> value`` schema mapping of everything else.
    deflection_m : float
        ``vehicle.tire_deflection_m`` [m].
    compression_indices_g_cm3 : sequence of float
        Grid of ``soil.compression_index_g_cm3`` [g/cm^3].
    preconsolidation_stresses_kpa : sequence of float
        Grid of ``soil.preconsolidation_stress_kpa`` [kPa].
    saturation_slopes_g_cm3 : sequence of float
        Grid of ``soil.saturation_slope_g_cm3`` [g/cm^3].
    targets_pct : Mapping
        Paper values of the targets [%].
    max_density_g_cm3 : float
        Plausibility limit of the final density [g/cm^3].
    rise_ratio_limit : float
        Largest accepted ratio of a pass's density rise to the previous one's [-].

    Returns
    -------
    list of dict
        The fields of one :class:`CalibrationCandidate` per grid point, in grid order.

    """
    c_grid = np.asarray(compression_indices_g_cm3, dtype=float)[:, None, None]
    sk_grid = np.asarray(preconsolidation_stresses_kpa, dtype=float)[None, :, None]
    st_grid = np.asarray(saturation_slopes_g_cm3, dtype=float)[None, None, :]
    shape = np.broadcast_shapes(c_grid.shape, sk_grid.shape, st_grid.shape)
    v0, v1, v2 = SPEEDS_M_S
    s0, s1, s2 = SATURATIONS_PCT

    def run(p: TerrainParams, speed: float) -> ElementPasses:
        law = dataclasses.replace(
            compaction_law(p),
            compression_index_kg_m3=c_grid * KG_M3_PER_G_CM3,
            reference_stress_pa=sk_grid * PA_PER_KPA,
            saturation_slope_kg_m3=st_grid * KG_M3_PER_G_CM3,
        )
        return element_passes(p, speed, law=law)

    base = TerrainParams.from_mapping(params).replace(
        {'vehicle.tire_deflection_m': float(deflection_m)}
    )
    by_speed = {v: run(base, v) for v in SPEEDS_M_S}
    by_saturation = {
        s: run(base.replace({'soil.saturation_pct': s}), SATURATION_SPEED_M_S) for s in (s0, s2)
    }
    if SATURATION_SPEED_M_S in by_speed and base['soil.saturation_pct'] == s1:
        by_saturation[s1] = by_speed[SATURATION_SPEED_M_S]
    else:
        by_saturation[s1] = run(base.replace({'soil.saturation_pct': s1}), SATURATION_SPEED_M_S)
    stats = pass_statistics(by_speed[ELEMENT_SPEED_M_S])
    final = {v: h.final_density_kg_m3 for v, h in by_speed.items()}
    final_sat = {s: h.final_density_kg_m3 for s, h in by_saturation.items()}
    metrics = {
        'density_change_growth_pct': stats.density_change_growth_pct,
        'peak_power_drop_pct': stats.peak_power_drop_pct,
        'final_density_change_3_pct': relative_change_pct(final[v1], final[v0]),
        'final_density_change_6_pct': relative_change_pct(final[v2], final[v0]),
        'final_density_change_s50_pct': relative_change_pct(final_sat[s1], final_sat[s0]),
        'final_density_change_s70_pct': relative_change_pct(final_sat[s2], final_sat[s0]),
        'density_rise_relative_pct': stats.density_rise_relative_pct,
    }
    metrics = {k: np.broadcast_to(m, shape) for k, m in metrics.items()}
    score = sum((metrics[k] / target - 1.0) ** 2 for k, target in targets_pct.items())
    max_final = np.max(
        [np.broadcast_to(f, shape) for f in (*final.values(), *final_sat.values())], axis=0
    )
    rise_ratio = np.max(
        [np.broadcast_to(pass_statistics(h).largest_rise_ratio, shape) for h in by_speed.values()],
        axis=0,
    )
    plausible = max_final / KG_M3_PER_G_CM3 <= max_density_g_cm3
    feasible = plausible & (rise_ratio <= rise_ratio_limit)
    score = np.where(feasible, score, np.inf)
    return [
        {
            'tire_deflection_m': float(deflection_m),
            'compression_index_g_cm3': float(c_grid[idx[0], 0, 0]),
            'preconsolidation_stress_kpa': float(sk_grid[0, idx[1], 0]),
            'saturation_slope_g_cm3': float(st_grid[0, 0, idx[2]]),
            'score': float(score[idx]),
            'metrics_pct': {k: float(m[idx]) for k, m in metrics.items()},
            'max_final_density_g_cm3': float(max_final[idx]) / KG_M3_PER_G_CM3,
            'largest_rise_ratio': float(rise_ratio[idx]),
        }
        for idx in np.ndindex(shape)
    ]


def write_calibration(path: str | Path, candidates: Sequence[CalibrationCandidate]) -> None:
    """
    Write the calibration candidates as CSV, one line each, in the given order.

    Parameters
    ----------
    path : str or Path
        File to write.
    candidates : sequence of CalibrationCandidate
        From :func:`calibrate`.

    Raises
    ------
    OSError
        When the file cannot be written.

    """
    keys = list(candidates[0].metrics_pct) if candidates else []
    with Path(path).open('w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(
            [
                'vehicle.tire_deflection_m',
                'soil.compression_index_g_cm3',
                'soil.preconsolidation_stress_kpa',
                'soil.saturation_slope_g_cm3',
                'score',
                'max_final_density_g_cm3',
                'largest_rise_ratio',
                *keys,
            ]
        )
        for cand in candidates:
            writer.writerow(
                [
                    cand.tire_deflection_m,
                    cand.compression_index_g_cm3,
                    cand.preconsolidation_stress_kpa,
                    cand.saturation_slope_g_cm3,
                    f'{cand.score:.6g}',
                    f'{cand.max_final_density_g_cm3:.4f}',
                    f'{cand.largest_rise_ratio:.4f}',
                    *(f'{cand.metrics_pct[k]:.4g}' for k in keys),
                ]
            )


def describe_candidate(cand: CalibrationCandidate) -> str:
    """
    Describe a candidate in one line: its parameters, score and each target's value.

    Parameters
    ----------
    cand : CalibrationCandidate
        From :func:`calibrate`.

    Returns
    -------
    str

    """
    m = cand.metrics_pct
    return (
        f'deflection {cand.tire_deflection_m:.3f} m, C {cand.compression_index_g_cm3:.2f}, '
        f'sigma_k {cand.preconsolidation_stress_kpa:g} kPa, '
        f'S_T {cand.saturation_slope_g_cm3:.2f} | score {cand.score:.3f} | '
        f'growth {m["density_change_growth_pct"]:.1f} %, '
        f'power {m["peak_power_drop_pct"]:.1f} %, '
        f'speed {m["final_density_change_3_pct"]:.2f} / '
        f'{m["final_density_change_6_pct"]:.2f} %, '
        f'S {m["final_density_change_s50_pct"]:.2f} / '
        f'{m["final_density_change_s70_pct"]:.2f} %, '
        f'max density {cand.max_final_density_g_cm3:.3f} g/cm^3, '
        f'rise ratio {cand.largest_rise_ratio:.2f}'
    )
