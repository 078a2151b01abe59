"""
Tests of the result log in bounded memory (issue 12, section 2).

The summary's aggregates run over every row, wheels.csv can be streamed as rows are
added, the rows kept for the plots stay bounded and evenly spaced, and the rut map of
a huge drive is binned to a pixel budget instead of a dense image over its extent.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import tracemalloc
from typing import Any

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest
from terrain_soil.core.results import MECHANISMS, VEHICLE_FIELDS, WHEEL_FIELDS
from terrain_soil.report.log import field_of, mechanism_energy_j, POWER_FIELDS, ResultLog
from terrain_soil.report.outputs import write_outputs
from terrain_soil.report.plots import (
    plot_eval_rut_map,
    rut_map_image,
    RUT_MAP_MAX_ASPECT,
    stretched_axis,
)
from terrain_soil.report.summary import summarize
from terrain_soil.report.wheels_csv import CSV_COLUMNS, write_wheels_csv

WHEELS = ['left_front', 'right_front', 'left_rear', 'right_rear']
STEP_S = 0.01
N_ROWS = 400


def _rows(n: int = N_ROWS, seed: int = 3) -> list[tuple[Any, ...]]:
    """Return random add_row arguments: a stale stretch, a model reset, NaN poses, a jump."""
    rng = np.random.default_rng(seed)
    rows = []
    model_time_s = 0.0
    x_m, y_m = 100.0, -20.0
    for k in range(n):
        stale = 120 <= k < 130
        if k == 200:
            model_time_s = 0.0
        if not stale:
            model_time_s += STEP_S
        table = rng.normal(scale=50.0, size=(len(WHEELS), len(WHEEL_FIELDS)))
        table[:, WHEEL_FIELDS.index('sinkage_m')] = rng.uniform(0.0, 0.05, len(WHEELS))
        vehicle = rng.normal(scale=100.0, size=len(VEHICLE_FIELDS))
        x_m += 0.1 + (60.0 if k == 300 else 0.0)
        y_m += 0.05
        pose = None if k % 37 == 5 else (x_m, math.nan if k % 41 == 7 else y_m, 0.0)
        rows.append((k * STEP_S, model_time_s, table, vehicle, pose, stale))
    return rows


def _log(rows: list[tuple[Any, ...]], **kwargs: Any) -> ResultLog:
    log = ResultLog(WHEELS, **kwargs)
    for row in rows:
        log.add_row(*row)
    return log


def _assert_same(got: Any, want: Any, where: str = 'summary') -> None:
    """Compare JSON values: floats to summation order, everything else exactly."""
    if isinstance(want, dict):
        assert list(got) == list(want), where
        for key in want:
            _assert_same(got[key], want[key], f'{where}.{key}')
    elif isinstance(want, float) and isinstance(got, float):
        assert got == pytest.approx(want, rel=1e-9, abs=2e-3), where
    else:
        assert got == want, where


def _old_csv(log: ResultLog) -> str:
    """Return wheels.csv as the whole-log writer formatted it before streaming existed."""
    a = log.arrays()
    order = [WHEEL_FIELDS.index(c) for c in CSV_COLUMNS]
    lines = ['time_s,wheel,' + ','.join(CSV_COLUMNS)]
    for t, table in zip(a['time_s'], a['table']):
        for name, row in zip(log.wheel_names, table[:, order]):
            lines.append(f'{t:.6f},{name},' + ','.join(f'{v:.9g}' for v in row))
    return '\n'.join(lines) + '\n'


def _reductions(log: ResultLog) -> dict[str, Any]:
    """Return the summary's numbers as reductions over every row of an unbounded log."""
    a = log.arrays()
    table, vehicle = a['table'], a['vehicle']
    tau = a['model_time_s']
    dt = np.diff(np.concatenate(([0.0], tau)))
    dt = np.where(dt < 0.0, tau, dt)
    powers = np.stack([field_of(table, f) for f in POWER_FIELDS], axis=-1)
    live = ~a['stale']
    ok = np.isfinite(a['x_m']) & np.isfinite(a['y_m'])
    step = np.hypot(np.diff(a['x_m'][ok]), np.diff(a['y_m'][ok]))
    return {
        'energy_j': np.cumsum(powers * dt[:, None, None], axis=0),
        'peak_power_w': field_of(table, 'power_w').max(axis=0),
        'mean_power_w': field_of(table, 'power_w').mean(axis=0),
        'mean_power_by_mechanism_w': powers.mean(axis=0),
        'vehicle_peak_power_w': vehicle[:, VEHICLE_FIELDS.index('total_power_w')].max(),
        'vehicle_mean_power_w': vehicle[:, VEHICLE_FIELDS.index('total_power_w')].mean(),
        'max_sinkage_m': field_of(table, 'sinkage_m').max(axis=0),
        'final_sinkage_m': field_of(table, 'sinkage_m')[-1],
        'min_slide_out_margin': vehicle[live, VEHICLE_FIELDS.index('slide_out_margin')].min(),
        'stale_steps': int((~live).sum()),
        'distance_m': float(step[step < 50.0].sum()),
    }


def test_streamed_csv_has_the_bytes_of_the_whole_log_csv(tmp_path: Path) -> None:
    rows = _rows(60)
    with ResultLog(WHEELS, csv_path=tmp_path / 'streamed.csv', max_rows=4) as streamed:
        for row in rows:
            streamed.add_row(*row)
    full = _log(rows)
    write_wheels_csv(tmp_path / 'whole.csv', full)
    whole = (tmp_path / 'whole.csv').read_bytes()
    assert (tmp_path / 'streamed.csv').read_bytes() == whole
    assert whole == _old_csv(full).encode()
    assert len(whole.splitlines()) == 1 + len(rows) * len(WHEELS)


# inf - inf in the aggregates of the second row warns, as numpy's reductions would.
@pytest.mark.filterwarnings('ignore:invalid value:RuntimeWarning')
def test_streamed_csv_keeps_odd_wheel_names_and_values(tmp_path: Path) -> None:
    names = ['w%d', 'w%%s', 'x']
    table = np.array(
        [[np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308, 0.1] * 2] * 3
    )
    with ResultLog(names, csv_path=tmp_path / 'wheels.csv') as log:
        log.add_row(1e-7, 0.0, table, np.zeros(len(VEHICLE_FIELDS)), None, True)
        log.add_row(12345.6789015, 0.01, -table, np.zeros(len(VEHICLE_FIELDS)), None, False)
    assert (tmp_path / 'wheels.csv').read_text() == _old_csv(log)


def test_streamed_csv_of_no_rows_is_the_header(tmp_path: Path) -> None:
    log = ResultLog(WHEELS, csv_path=tmp_path / 'wheels.csv')
    log.close()
    log.close()
    assert (tmp_path / 'wheels.csv').read_text() == 'time_s,wheel,' + ','.join(CSV_COLUMNS) + '\n'
    with pytest.raises(ValueError, match='closed'):
        log.add_row(*_rows(1)[0])


def test_summary_of_a_bounded_log_equals_the_unbounded_one() -> None:
    rows = _rows()
    full, bounded = _log(rows), _log(rows, max_rows=8)
    assert bounded.rows_dropped > 0
    want = summarize(full, duration_s=4.0, rate_hz=100.0, rejections={'nan': 2})
    got = summarize(bounded, duration_s=4.0, rate_hz=100.0, rejections={'nan': 2})
    _assert_same(got, want)
    assert got['steps'] == N_ROWS and got['stale_steps'] == 10
    json.dumps(got, allow_nan=False)


def test_running_aggregates_equal_reductions_over_every_row() -> None:
    rows = _rows()
    full = _log(rows)
    want = _reductions(full)
    for log in (full, _log(rows, max_rows=5)):
        totals = log.totals()
        assert_allclose(totals.energy_j, want['energy_j'][-1], rtol=1e-12, atol=0)
        for name in (
            'peak_power_w',
            'mean_power_w',
            'mean_power_by_mechanism_w',
            'vehicle_peak_power_w',
            'vehicle_mean_power_w',
            'max_sinkage_m',
            'final_sinkage_m',
            'min_slide_out_margin',
            'distance_m',
        ):
            assert_allclose(getattr(totals, name), want[name], rtol=1e-12, atol=1e-12)
        assert totals.stale_steps == want['stale_steps'] == log.stale_steps
    # The jump of 60 m and the NaN poses are left out of the path.
    assert 0.0 < want['distance_m'] < 0.12 * N_ROWS


def test_nan_in_a_dropped_row_reaches_the_aggregates_as_in_a_reduction() -> None:
    rows = _rows(100)
    table = rows[33][2].copy()
    table[1, WHEEL_FIELDS.index('power_w')] = np.nan
    table[2, WHEEL_FIELDS.index('sinkage_m')] = np.nan
    vehicle = rows[33][3].copy()
    vehicle[VEHICLE_FIELDS.index('slide_out_margin')] = np.nan
    rows[33] = rows[33][:2] + (table, vehicle) + rows[33][4:]
    full, bounded = _log(rows), _log(rows, max_rows=4)
    assert 33 not in np.round(bounded.arrays()['time_s'] / STEP_S).astype(int)
    want, totals = _reductions(full), bounded.totals()
    assert np.isnan(totals.peak_power_w[1]) and np.isnan(totals.max_sinkage_m[2])
    assert np.isnan(totals.min_slide_out_margin)
    for name in ('peak_power_w', 'mean_power_w', 'max_sinkage_m', 'min_slide_out_margin'):
        assert_allclose(getattr(totals, name), want[name], rtol=1e-12)
    summary = summarize(bounded, duration_s=1.0, rate_hz=100.0)
    _assert_same(summary, summarize(full, duration_s=1.0, rate_hz=100.0))
    assert summary['per_wheel'][WHEELS[1]]['peak_power_w'] is None
    assert summary['min_slide_out_margin'] is None


def test_empty_log_summary_has_zeros_and_no_margin() -> None:
    summary = summarize(ResultLog(WHEELS, max_rows=2), duration_s=0.0, rate_hz=100.0)
    assert summary['energy_j'] == 0.0 and summary['peak_power_w'] == 0.0
    assert summary['min_slide_out_margin'] is None
    assert summary['per_wheel'][WHEELS[0]]['max_sinkage_m'] == 0.0


@pytest.mark.parametrize('max_rows', [1, 3, 10])
def test_kept_rows_are_evenly_spaced_bounded_and_end_at_the_newest(max_rows: int) -> None:
    rows = _rows(300)
    log = ResultLog(WHEELS, max_rows=max_rows)
    for n, row in enumerate(rows, start=1):
        log.add_row(*row)
        index = np.round(log.arrays()['time_s'] / STEP_S).astype(int)
        assert len(index) <= 2 * max_rows
        assert index[-1] == n - 1
        body = index if (n - 1) % log.row_stride == 0 else index[:-1]
        assert_array_equal(body, log.row_stride * np.arange(len(body)))
        assert log.rows_dropped == n - len(index)
    assert log.row_stride > 1 and len(log) == 300


def test_unbounded_log_keeps_every_row() -> None:
    rows = _rows(150)
    log = _log(rows)
    a = log.arrays()
    assert log.rows_dropped == 0 and log.row_stride == 1
    assert_array_equal(a['table'], np.stack([r[2] for r in rows]))
    assert_array_equal(a['stale'], [r[5] for r in rows])
    assert_array_equal(log.stale, a['stale'])


def test_mechanism_energy_at_kept_rows_equals_the_full_integral() -> None:
    rows = _rows()
    full, bounded = _log(rows), _log(rows, max_rows=7)
    index = np.round(bounded.arrays()['time_s'] / STEP_S).astype(int)
    energy = mechanism_energy_j(bounded)
    assert energy.shape == (len(index), len(WHEELS), len(MECHANISMS))
    assert_array_equal(energy, mechanism_energy_j(full)[index])
    assert_allclose(mechanism_energy_j(full), _reductions(full)['energy_j'], rtol=1e-12)


def test_write_outputs_keeps_a_streamed_csv(tmp_path: Path) -> None:
    csv_path = tmp_path / 'wheels.csv'
    log = ResultLog(WHEELS, csv_path=csv_path, max_rows=4)
    for row in _rows(50):
        log.add_row(*row)
    inode = csv_path.stat().st_ino
    summary = summarize(log, duration_s=0.5, rate_hz=100.0)
    files = write_outputs(tmp_path, log, summary, None)
    assert files == [csv_path, tmp_path / 'summary.json']
    assert csv_path.read_bytes() == _old_csv(_log(_rows(50))).encode()
    assert csv_path.stat().st_ino == inode
    with pytest.raises(ValueError, match='closed'):
        log.add_row(*_rows(1)[0])


def test_write_outputs_refuses_a_bounded_log_without_its_rows(tmp_path: Path) -> None:
    log = _log(_rows(50), max_rows=4)
    summary = summarize(log, duration_s=0.5, rate_hz=100.0)
    with pytest.raises(ValueError, match='every step'):
        write_outputs(tmp_path, log, summary, None)
    assert list(tmp_path.iterdir()) == []


def test_max_rows_below_one_is_refused() -> None:
    with pytest.raises(ValueError, match='max_rows'):
        ResultLog(WHEELS, max_rows=0)


def test_a_row_of_the_wrong_shape_is_refused_before_anything_is_counted(tmp_path: Path) -> None:
    log = ResultLog(WHEELS, csv_path=tmp_path / 'wheels.csv')
    row = _rows(1)[0]
    with pytest.raises(ValueError, match='wheel table'):
        log.add_row(row[0], row[1], row[2][:3], row[3], row[4], row[5])
    log.add_row(*row)
    log.close()
    assert len(log) == 1 and log.totals().steps == 1
    assert (tmp_path / 'wheels.csv').read_text() == _old_csv(log)


def _huge_drive_columns() -> dict[str, np.ndarray]:
    """Return columns at 0.05 m along the border of a 1000 m square (a huge drive's ruts)."""
    resolution = 0.05
    side = np.arange(20001) * resolution
    edge = np.zeros_like(side)
    x = np.concatenate([side, side, edge, edge + 1000.0]) + 350_000.0
    y = np.concatenate([edge, edge + 1000.0, side, side]) + 5_800_000.0
    rut = np.full(len(x), 0.02)
    rut[0] = 0.09
    return {'x_m': x, 'y_m': y, 'rut_depth_m': rut}


def test_rut_map_of_a_huge_drive_is_binned_to_the_pixel_budget(tmp_path: Path) -> None:
    columns = _huge_drive_columns()
    tracemalloc.start()
    try:
        image = rut_map_image(columns['x_m'], columns['y_m'], columns['rut_depth_m'], 0.05)
        peak_bytes = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # A dense image at 0.05 m would be 20001 x 20001 float64: 3.2 GB.
    assert peak_bytes < 50e6
    assert image.pixel_m == pytest.approx(0.05 * 16)
    assert image.image_mm.shape == (1251, 1251)
    assert np.nanmax(image.image_mm) == pytest.approx(90.0)
    assert image.image_mm[0, 0] == pytest.approx(90.0)
    assert np.isnan(image.image_mm[600, 600])
    assert image.extent_m[0] == pytest.approx(350_000.0 - 0.025)
    assert image.extent_m[1] - image.extent_m[0] == pytest.approx(1251 * 0.8)
    path = plot_eval_rut_map(
        tmp_path / 'rut_map.png',
        columns['x_m'],
        columns['y_m'],
        columns['rut_depth_m'],
        0.05,
        np.array([350_000.0, 351_000.0]),
        np.array([5_800_000.0, 5_800_000.0]),
    )
    assert path.stat().st_size > 0


def test_small_rut_map_has_one_pixel_per_column() -> None:
    resolution = 0.05
    cx, cy = np.meshgrid(np.arange(30), np.arange(20))
    keep = (cx + cy) % 3 != 0
    x = 12.0 + resolution * cx[keep]
    y = -4.0 + resolution * cy[keep]
    rut = 1e-3 * (1.0 + cx[keep] + 30 * cy[keep])
    image = rut_map_image(x, y, rut, resolution)
    assert image.pixel_m == resolution
    assert image.image_mm.shape == (20, 30)
    assert_allclose(image.image_mm[cy[keep], cx[keep]], 1e3 * rut)
    assert np.isnan(image.image_mm[~keep]).all()
    assert_allclose(image.extent_m, (11.975, 13.475, -4.025, -3.025))


def test_a_long_thin_rut_map_is_stretched_and_says_so() -> None:
    # A straight 1 km out and back, 6 m wide: the short side is stretched.
    assert stretched_axis(1006.0, 6.0) == 'y'
    assert stretched_axis(6.0, 1006.0) == 'x'
    # The figure-eight, and a map at exactly the bound, stay to scale.
    assert stretched_axis(40.0, 25.0) is None
    assert stretched_axis(RUT_MAP_MAX_ASPECT * 10.0, 10.0) is None
    assert stretched_axis(0.0, 5.0) is None
