"""
The result log of a fleet run: every vehicle's wheels in one log, and each vehicle's totals.

Several vehicles on one soil (``vehicles.names``) give one wheels.csv, one summary and
one set of plots over all their wheels, named ``<vehicle>/<wheel>``: :class:`FleetLog`
keeps that log (a :class:`~terrain_soil.report.log.ResultLog`) and one per vehicle for
its own energy, distance and sinkage (its aggregates only: it keeps almost no rows),
so that memory does not grow with the run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
import math
from pathlib import Path
from typing import Any

import numpy as np
from terrain_soil.core.results import MECHANISMS, StepResult, VEHICLE_FIELDS
from terrain_soil.report.log import ResultLog
from terrain_soil.report.summary import summarize

__all__ = ['FleetLog', 'fleet_wheel_names', 'vehicle_entry', 'vehicles_section']

# Vehicle-row fields that add over the vehicles; the others take the smallest (the worst).
_ADDED = np.array([f in ('total_power_w', 'total_energy_j') for f in VEHICLE_FIELDS])
# The per-vehicle keys of summary.json's ``vehicles`` section, from each one's summary.
_VEHICLE_KEYS = (
    'energy_j',
    'energy_by_mechanism_j',
    'distance_m',
    'energy_per_distance_j_m',
    'max_sinkage_m',
    'mean_power_w',
    'stale_steps',
)


def _r(value: float, digits: int) -> float | None:
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def vehicle_entry(summary: Mapping[str, Any]) -> dict[str, Any]:
    """
    Return one vehicle's entry of summary.json's ``vehicles`` section, from its own summary.

    Its energy (in total and by mechanism) [J], distance [m], energy per metre [J/m],
    compaction per metre [J/m] and share of the energy, max sinkage [m], mean power [W],
    stale steps and steps.
    """
    entry = {key: summary[key] for key in _VEHICLE_KEYS}
    energy = summary['energy_j'] or 0.0
    distance = summary['distance_m'] or 0.0
    compaction = summary['energy_by_mechanism_j']['compaction'] or 0.0
    entry['compaction_per_distance_j_m'] = _r(compaction / distance, 4) if distance else None
    entry['compaction_share'] = _r(compaction / energy, 6) if energy else None
    entry['steps'] = summary['steps']
    return entry


def vehicles_section(summaries: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """
    Build summary.json's ``vehicles`` section from each vehicle's own summary.

    ``names``, ``per_vehicle`` (:func:`vehicle_entry` of each) and ``total``: the energy,
    energy by mechanism and distance summed over the vehicles, and the deepest sinkage.
    The evaluator and the demo's convoy write the same section.
    """
    per_vehicle = {name: vehicle_entry(s) for name, s in summaries.items()}
    energy = np.zeros(len(MECHANISMS))
    for s in summaries.values():
        energy += [s['energy_by_mechanism_j'][m] or 0.0 for m in MECHANISMS]
    distance_m = sum(v['distance_m'] or 0.0 for v in per_vehicle.values())
    sinkage = [v['max_sinkage_m'] for v in per_vehicle.values() if v['max_sinkage_m'] is not None]
    return {
        'names': list(summaries),
        'per_vehicle': per_vehicle,
        'total': {
            'energy_j': _r(energy.sum(), 3),
            'energy_by_mechanism_j': {m: _r(energy[k], 3) for k, m in enumerate(MECHANISMS)},
            'distance_m': _r(distance_m, 4),
            'max_sinkage_m': max(sinkage) if sinkage else None,
        },
    }


def fleet_wheel_names(vehicles: Sequence[tuple[str, Sequence[str]]]) -> list[str]:
    """Return the wheels of all vehicles as ``<vehicle>/<wheel>``, in vehicle order."""
    return [f'{name}/{wheel}' for name, wheels in vehicles for wheel in wheels]


class FleetLog:
    """
    The steps of several vehicles on one soil: one log over all wheels, one per vehicle.

    Parameters
    ----------
    vehicles : sequence of (str, sequence of str)
        Each vehicle's name and wheel names, in the order of the step results.
    csv_path : str or Path, optional
        Stream wheels.csv of all wheels here (see :class:`ResultLog`).
    max_rows : int, optional
        Bound of the rows the log of all wheels keeps for the plots.
    terrain_codes : mapping of int to str, optional
        The terrain-code map's codes and names (see :class:`ResultLog`).
    distance_from_twist : bool, default False
        Each vehicle's distance from its twist (see :class:`ResultLog`).

    Attributes
    ----------
    log : ResultLog
        All wheels (``<vehicle>/<wheel>``): wheels.csv, the summary's totals, the plots.
        Its vehicle row adds the power and energy of the vehicles and takes the smallest
        of the other fields; its pose (the rut map's path) is the first vehicle's, and
        a step is stale when every vehicle's is.
    vehicle_logs : dict of str to ResultLog
        Each vehicle's steps (aggregates only), for its energy, distance and sinkage.

    """

    def __init__(
        self,
        vehicles: Sequence[tuple[str, Sequence[str]]],
        *,
        csv_path: str | Path | None = None,
        max_rows: int | None = None,
        terrain_codes: Mapping[int, str] | None = None,
        distance_from_twist: bool = False,
    ) -> None:
        self.log = ResultLog(
            fleet_wheel_names(vehicles),
            csv_path=csv_path,
            max_rows=max_rows,
            terrain_codes=terrain_codes,
            distance_from_twist=distance_from_twist,
        )
        self.vehicle_logs = {
            name: ResultLog(wheels, max_rows=1, distance_from_twist=distance_from_twist)
            for name, wheels in vehicles
        }

    def add(
        self,
        time_s: float,
        results: Sequence[StepResult],
        poses: Sequence[tuple[float, float, float] | None],
        stale: Sequence[bool],
        *,
        speeds_m_s: Sequence[float | None],
    ) -> None:
        """Append one step: each vehicle's result, pose, stale flag and base speed [s, m/s]."""
        for log, result, pose, own_stale, speed in zip(
            self.vehicle_logs.values(), results, poses, stale, speeds_m_s
        ):
            log.add(time_s, result, pose, own_stale, speed_m_s=speed)
        rows = np.stack([r.vehicle_row() for r in results])
        vehicle = np.where(_ADDED, rows.sum(axis=0), rows.min(axis=0))
        codes = None
        if self.log.terrain_codes is not None:
            codes = np.concatenate([r.terrain_code for r in results])
        self.log.add_row(
            time_s,
            results[0].time_s,
            np.concatenate([r.wheel_table() for r in results]),
            vehicle,
            poses[0],
            all(stale),
            terrain_code=codes,
            speed_m_s=speeds_m_s[0],
        )

    def close(self) -> None:
        """Finish the streamed wheels.csv (see :meth:`ResultLog.close`)."""
        self.log.close()

    def summarize(
        self,
        *,
        duration_s: float,
        rate_hz: float,
        rejections: dict[str, int] | None = None,
        extra: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """
        Summarize the run as :func:`~terrain_soil.report.summary.summarize`, with ``vehicles``.

        ``distance_m`` is the sum of the vehicles' distances (vehicle-metres), and
        ``energy_per_distance_j_m`` the energy of all over it; ``vehicles`` is
        :func:`vehicles_section` of the vehicles' own summaries.
        """
        summary = summarize(
            self.log, duration_s=duration_s, rate_hz=rate_hz, rejections=rejections, extra=extra
        )
        section = vehicles_section({
            name: summarize(log, duration_s=duration_s, rate_hz=rate_hz)
            for name, log in self.vehicle_logs.items()
        })
        distance_m = section['total']['distance_m'] or 0.0
        summary['distance_m'] = _r(distance_m, 4)
        summary['energy_per_distance_j_m'] = (
            _r(summary['energy_j'] / distance_m, 4)
            if distance_m > 0.0 and summary['energy_j'] is not None
            else None
        )
        section['total']['max_sinkage_m'] = summary['max_sinkage_m']
        summary['vehicles'] = section
        return summary
