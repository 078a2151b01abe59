"""The summary of a run (summary.json) and its per-wheel table for a terminal."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from terrain_soil.core.results import MECHANISMS, VEHICLE_FIELDS
from terrain_soil.report.log import (
    field_of,
    mechanism_energy_j,
    path_length_m,
    POWER_FIELDS,
    ResultLog,
)

__all__ = ['format_wheel_table', 'summarize']


def _r(value: float, digits: int = 6) -> float | None:
    """Round to a JSON-safe float (None for NaN or inf)."""
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def summarize(
    log: ResultLog,
    *,
    duration_s: float,
    rate_hz: float,
    rejections: dict[str, int] | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """
    Summarize a run: distance, duration, energy, power, sinkage, slide-out margin.

    Parameters
    ----------
    log : ResultLog
        Every step.
    duration_s : float
        Span of the inputs [s].
    rate_hz : float
        Step rate [Hz].
    rejections : dict, optional
        Rejected input messages by kind.
    extra : dict, optional
        Further keys (topics used, notes), copied in.

    Returns
    -------
    dict
        JSON-ready; energies in J, powers in W, lengths in m.

    """
    a = log.arrays()
    table = a['table']
    names = log.wheel_names
    live = ~a['stale']
    energy = mechanism_energy_j(log)
    final = energy[-1] if len(energy) else np.zeros((len(names), len(MECHANISMS)))
    total_power = (
        a['vehicle'][:, VEHICLE_FIELDS.index('total_power_w')]
        if len(a['vehicle'])
        else np.zeros(0)
    )
    sinkage = field_of(table, 'sinkage_m') if len(table) else np.zeros((0, len(names)))
    margin = (
        a['vehicle'][live, VEHICLE_FIELDS.index('slide_out_margin')] if live.any() else np.zeros(0)
    )
    distance = path_length_m(a['x_m'], a['y_m'])
    total_energy = float(final.sum())
    per_wheel = {}
    for w, name in enumerate(names):
        wheel_power = field_of(table, 'power_w')[:, w] if len(table) else np.zeros(0)
        per_wheel[name] = {
            'energy_j': _r(final[w].sum(), 3),
            'energy_by_mechanism_j': {m: _r(final[w, k], 3) for k, m in enumerate(MECHANISMS)},
            'peak_power_w': _r(wheel_power.max() if len(wheel_power) else 0.0, 3),
            'mean_power_w': _r(wheel_power.mean() if len(wheel_power) else 0.0, 3),
            'mean_power_by_mechanism_w': {
                m: _r(field_of(table, f)[:, w].mean() if len(table) else 0.0, 3)
                for m, f in zip(MECHANISMS, POWER_FIELDS)
            },
            'max_sinkage_m': _r(sinkage[:, w].max() if len(sinkage) else 0.0, 6),
            'final_sinkage_m': _r(sinkage[-1, w] if len(sinkage) else 0.0, 6),
        }
    summary: dict[str, Any] = {
        'duration_s': _r(duration_s, 6),
        'distance_m': _r(distance, 4),
        'steps': len(log),
        'stale_steps': int((~live).sum()),
        'rate_hz': _r(rate_hz, 6),
        'wheels': names,
        'mechanisms': list(MECHANISMS),
        'energy_j': _r(total_energy, 3),
        'energy_by_mechanism_j': {m: _r(final[:, k].sum(), 3) for k, m in enumerate(MECHANISMS)},
        'energy_per_distance_j_m': _r(total_energy / distance, 4) if distance > 0.0 else None,
        'peak_power_w': _r(total_power.max() if len(total_power) else 0.0, 3),
        'mean_power_w': _r(total_power.mean() if len(total_power) else 0.0, 3),
        'max_sinkage_m': _r(sinkage.max() if sinkage.size else 0.0, 6),
        'min_slide_out_margin': _r(margin.min(), 6) if len(margin) else None,
        'per_wheel': per_wheel,
        'input_rejections': dict(sorted((rejections or {}).items())),
    }
    summary.update(extra or {})
    return summary


def format_wheel_table(summary: dict[str, Any]) -> str:
    """Format the per-wheel table of a summary: sinkage, energy and mean power by mechanism."""
    short = {
        'compaction': 'compact',
        'longitudinal_bulldozing': 'long.bull',
        'lateral_bulldozing': 'lat.bull',
        'shear': 'shear',
    }
    head = f'{"wheel":<12}{"max sink mm":>12}{"energy kJ":>11}' + ''.join(
        f'{short[m] + " W":>13}' for m in MECHANISMS
    )
    lines = [head, '-' * len(head)]
    for name, w in summary['per_wheel'].items():
        lines.append(
            f'{name:<12}{1e3 * (w["max_sinkage_m"] or 0.0):>12.2f}'
            f'{1e-3 * (w["energy_j"] or 0.0):>11.2f}'
            + ''.join(f'{w["mean_power_by_mechanism_w"][m] or 0.0:>13.1f}' for m in MECHANISMS)
        )
    lines.append(
        f'{"vehicle":<12}{1e3 * (summary["max_sinkage_m"] or 0.0):>12.2f}'
        f'{1e-3 * (summary["energy_j"] or 0.0):>11.2f}'
    )
    return '\n'.join(lines)
