"""
The output folder of ``terrain-soil-calibrate``: fit.json, fitted_params.yaml, the plots.

Every file is written under a temporary name in the folder and renamed when complete,
``fit.json`` first, so a file of one of these names is always whole. A folder that
holds anything else, or these names without a ``fit.json`` of this tool, is refused;
a previous result of this tool is replaced only with ``force``.
"""

from __future__ import annotations

from collections.abc import Mapping
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from terrain_soil.core.params import params_yaml, TerrainParams
from terrain_soil.sweep.calibrate import (
    Calibration,
    CONFIDENCE,
    CORRELATION_LIMIT,
    indistinguishable_pairs,
    Measured,
)
from terrain_soil.sweep.errors import SweepError
from terrain_soil.sweep.measured import QUANTITIES, SCALE_METHODS

__all__ = [
    'FIT_JSON',
    'FITTED_PARAMS',
    'TOOL',
    'check_out_dir',
    'fit_document',
    'output_names',
    'write_results',
]

#: ``tool`` of fit.json, which marks a folder as this tool's.
TOOL = 'terrain-soil-calibrate'
FIT_JSON = 'fit.json'
FITTED_PARAMS = 'fitted_params.yaml'


def output_names() -> list[str]:
    """Return every file name this tool writes into its output folder."""
    return [FIT_JSON, FITTED_PARAMS] + [f'fit_{q}.png' for q in QUANTITIES]


def _temp_name(name: str) -> str:
    """Return the temporary name a file is written under before its rename."""
    # The suffix stays last, so that savefig still writes a PNG.
    return f'.tmp-{name}'


def check_out_dir(out: Path, *, force: bool) -> None:
    """
    Refuse an output folder that holds files this tool did not write, or an old result.

    Parameters
    ----------
    out : Path
        The ``--out`` folder; it need not exist.
    force : bool
        Allow replacing a previous result of this tool.

    Raises
    ------
    SweepError
        When ``out`` is not a folder, holds other files, or holds a previous result
        and ``force`` is False.

    """
    if not out.exists():
        return
    if not out.is_dir():
        raise SweepError(f'--out {out} exists and is not a folder')
    ours = set(output_names())
    temps = {_temp_name(n) for n in ours}
    entries = sorted(p.name for p in out.iterdir())
    foreign = [n for n in entries if n not in ours and n not in temps]
    if foreign:
        shown = ', '.join(foreign[:5]) + (', ...' if len(foreign) > 5 else '')
        raise SweepError(
            f'--out {out} holds files terrain-soil-calibrate did not write ({shown}); '
            'choose an empty or new folder'
        )
    finals = [n for n in entries if n in ours]
    if not finals:
        return
    if not _is_ours(out / FIT_JSON):
        raise SweepError(
            f'--out {out} holds {", ".join(finals)} but no fit.json of terrain-soil-calibrate; '
            'choose an empty or new folder'
        )
    if not force:
        raise SweepError(f'--out {out} holds a previous calibration; pass --force to replace it')


def _is_ours(path: Path) -> bool:
    """Tell whether ``path`` is a fit.json this tool wrote."""
    try:
        document = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(document, dict) and document.get('tool') == TOOL


def _number(value: float | None) -> float | None:
    """Return a JSON number, None for a missing or non-finite value."""
    return None if value is None or not math.isfinite(value) else float(value)


def fit_document(
    cal: Calibration,
    measured: Measured,
    *,
    bag: Path,
    params_path: Path,
    rate_hz: float,
    runner: str,
) -> dict[str, Any]:
    """
    Return the content of fit.json.

    Parameters
    ----------
    cal : Calibration
        The fit.
    measured : Measured
        The measured series it was fitted to.
    bag, params_path : Path
        The drive and the parameters file it started from.
    rate_hz : float
        Model step rate [Hz].
    runner : str
        Where the evaluations ran (``ray`` or ``serial``).

    Returns
    -------
    dict
        JSON-ready: numbers, lists, strings and None for what is undetermined.

    """
    names = cal.names
    correlation = {
        a: {b: _number(float(cal.correlation[i, j])) for j, b in enumerate(names)}
        for i, a in enumerate(names)
    }
    rms = {}
    for q, y in measured.values.items():
        r = cal.fitted_series[q] - y
        rms[q] = float(np.sqrt(np.mean(r * r)))
    return {
        'tool': TOOL,
        'fit': names,
        'values': cal.values,
        'intervals': cal.intervals,
        'confidence': CONFIDENCE,
        'interval_method': 'local curvature: covariance s^2 (J^T J)^-1 of the scaled '
        'residuals at the optimum, s^2 = sum(r^2) / (m - n); Student-t intervals',
        'standard_errors': {n: _number(v) for n, v in cal.standard_errors.items()},
        'correlation': correlation,
        'cannot_tell_apart': [
            {'parameters': [a, b], 'correlation': r}
            for a, b, r in indistinguishable_pairs(names, cal.correlation)
        ],
        'correlation_limit': CORRELATION_LIMIT,
        'start': cal.start,
        'start_cost': cal.start_cost,
        'cost': cal.cost,
        'residual_variance': _number(cal.residual_variance),
        'rms_residual': rms,
        'evaluations': cal.evaluations,
        'residual_scale': {
            'method': cal.scale_method,
            'description': SCALE_METHODS[cal.scale_method],
            'values': cal.scales,
        },
        'quantities': list(measured.quantities),
        'measured_rows': measured.rows,
        'residuals': cal.rows,
        'dof': cal.dof,
        'measured': str(measured.path),
        'bag': str(bag),
        'params': str(params_path),
        'rate_hz': rate_hz,
        'optimizer': 'scipy.optimize.least_squares, trust-region reflective, bounded by '
        'the schema; parameters scaled by their schema defaults; forward-difference Jacobian',
        'runner': runner,
        'success': cal.success,
        'message': cal.message,
        'notes': cal.notes,
    }


def _fitted_header(cal: Calibration, measured: Measured, bag: Path) -> str:
    """Return the comment lines of fitted_params.yaml: sources, values and intervals."""
    lines = [
        'terrain_soil parameters fitted by terrain-soil-calibrate',
        f'  measured: {measured.path}',
        f'  drive: {bag}',
    ]
    for name in cal.names:
        interval = cal.intervals[name]
        shown = (
            'undetermined'
            if interval is None
            else f'{100 * CONFIDENCE:g} % interval [{interval[0]:.6g}, {interval[1]:.6g}]'
        )
        lines.append(f'  {name} = {cal.values[name]:.6g}, {shown}')
    return '\n'.join(lines)


def write_results(
    out: Path,
    cal: Calibration,
    measured: Measured,
    base: TerrainParams,
    document: Mapping[str, Any],
    *,
    plots: bool = True,
) -> list[Path]:
    """
    Write fit.json, fitted_params.yaml and the residual plots into the output folder.

    Parameters
    ----------
    out : Path
        Output folder (created), checked by :func:`check_out_dir`.
    cal : Calibration
        The fit.
    measured : Measured
        The measured series.
    base : TerrainParams
        The parameters the fit started from; fitted_params.yaml is these with the
        fitted values.
    document : Mapping
        Content of fit.json (:func:`fit_document`).
    plots : bool, default True
        Draw ``fit_<quantity>.png`` for every measured quantity.

    Returns
    -------
    list of Path
        The files written, fit.json first.

    """
    out.mkdir(parents=True, exist_ok=True)
    bag = Path(str(document['bag']))
    fitted = base.replace(cal.values)
    staged: list[tuple[Path, Path]] = []

    def stage(name: str) -> Path:
        tmp = out / _temp_name(name)
        staged.append((tmp, out / name))
        return tmp

    try:
        stage(FIT_JSON).write_text(json.dumps(document, indent=2, allow_nan=False) + '\n')
        stage(FITTED_PARAMS).write_text(
            params_yaml(fitted.values, header=_fitted_header(cal, measured, bag))
        )
        if plots:
            from terrain_soil.report.calibration_plots import plot_calibration_series

            for q, y in measured.values.items():
                plot_calibration_series(
                    stage(f'fit_{q}.png'),
                    q,
                    measured.time_s,
                    measured.wheel_index,
                    measured.wheel_names,
                    y,
                    cal.fitted_series[q],
                    start=cal.start_series[q],
                )
        for tmp, final in staged:
            os.replace(tmp, final)
    except BaseException:
        # Interrupted or failed: leave no temporary file behind.
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    # A previous result's plots of quantities not measured this time would mislead.
    written = {final.name for _, final in staged}
    for name in output_names():
        if name not in written and (out / name).exists():
            (out / name).unlink()
    return [final for _, final in staged]
