"""
The paper's Section 4 scenarios: hand-worked values, the paper's trends, and the command.

The sweeps also run through the sweep executor on one local Ray session with 2 workers,
shared by the module (Ray takes seconds to start) and shut down after it.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
import csv
import dataclasses
import math
from typing import Any

import numpy as np
from numpy.testing import assert_allclose
import pytest
from terrain_soil import physics
from terrain_soil.core.model import compaction_law
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.paper.bulldozing import longitudinal_onset_m
from terrain_soil.paper.calibration import calibrate
from terrain_soil.paper.cli import main
from terrain_soil.paper.element import (
    element_history,
    element_loading,
    element_passes,
    ElementPasses,
    integrate_element,
    pass_statistics,
)
from terrain_soil.paper.figures import FIGURE_FILES
from terrain_soil.paper.settings import (
    PLAUSIBLE_DENSITY_G_CM3,
    RUT_DEPTHS_M,
    SATURATIONS_PCT,
    SPEEDS_M_S,
)
from terrain_soil.paper.sweeps import (
    element_task,
    Execution,
    history_of,
    run_checked,
    speed_sweep_tasks,
)
from terrain_soil.paper.table import PaperResults, RESULTS_FILE, run_paper, TABLE_FILE, TableRow
from terrain_soil.sweep.executor import run_tasks, TaskFailure
from terrain_soil.sweep.runner import start_ray

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'

#: The rows the table and the CSV promise, in order.
EXPECTED_KEYS = [
    'density_rise_relative_pct',
    'density_change_growth_pct',
    'density_change_mean_pct',
    'peak_power_drop_pct',
    'final_density_change_3_pct',
    'final_density_change_6_pct',
    'final_density_increase_change_3_pct',
    'final_density_increase_change_6_pct',
    'final_density_change_s50_pct',
    'final_density_change_s70_pct',
    'final_density_increase_change_s50_pct',
    'final_density_increase_change_s70_pct',
    'final_density_1p5_g_cm3',
    'lateral_power_orders_1p5_to_3',
    'lateral_power_orders_3_to_6',
    'lateral_displacement_ratio_10_25',
    'lateral_power_ratio_10_25',
    'lateral_trends_monotone',
    'max_speed_r5_m_s',
    'max_speed_r25_m_s',
    'max_speed_r100_m_s',
    'lateral_displacement_z0p05_mm',
    'longitudinal_onset_cm',
    'longitudinal_zero_then_rising',
    'longitudinal_6_vs_3_rel6_pct',
    'longitudinal_6_vs_3_rel3_pct',
    'longitudinal_6_vs_1p5_rel6_pct',
    'longitudinal_6_vs_1p5_rel1p5_pct',
    'longitudinal_power_phi_increasing',
    'vti_wismer_luth_resistance_ratio',
    'vti_brixius_resistance_ratio',
    'model_front_resistance_ratio',
    'model_mean_resistance_ratio',
]


@pytest.fixture(scope='module')
def params() -> TerrainParams:
    return TerrainParams.from_mapping()


@pytest.fixture(scope='module')
def results(params) -> PaperResults:
    return run_paper(params)


@pytest.fixture(scope='module')
def ray_session() -> Iterator[Any]:
    """Yield the module's local Ray session (2 workers), shut down after the module."""
    ray = start_ray(None, 2)
    yield ray
    ray.shutdown()


def _row(results: PaperResults, key: str) -> TableRow:
    return next(row for row in results.rows if row.key == key)


# --- single element ------------------------------------------------------------------
def test_element_loading_geometry(params):
    """Contact patch, pressure and tire arrivals from Table 1 and the axle stations by hand."""
    v = 3.0
    loading = element_loading(params, v)
    radius, deflection = 1.118 / 2.0, params['vehicle.tire_deflection_m']
    length = 2.0 * math.sqrt(deflection * (2.0 * radius - deflection))
    assert_allclose(loading.contact_length_m, length, rtol=1e-12)
    assert_allclose(loading.pressure_pa, 169e3 / 8.0 / (length * 0.279), rtol=1e-12)
    # Axles at 1.95, 0.75, -0.75, -1.95 m; the front tire starts 1.5 m before the element.
    assert_allclose(loading.arrival_s, (1.5 + np.array([0.0, 1.2, 2.7, 3.9])) / v, rtol=1e-12)


def test_element_stress_peaks_once_under_each_tire(params):
    """Each tire's peak is a lone patch's centre stress: the neighbours are >= 1.2 m away."""
    loading = element_loading(params, 3.0)
    lone = physics.rectangle_sigma_z(
        loading.pressure_pa,
        loading.contact_length_m,
        params['vehicle.tire_width_m'],
        0.0,
        0.0,
        0.05,
    )
    nearest = np.searchsorted(loading.time_s, loading.arrival_s)
    assert_allclose(loading.stress_pa[nearest], lone, rtol=0.01)
    assert loading.stress_pa[0] < 1e-4 * lone
    assert loading.stress_pa[-1] < 1e-4 * lone


def test_pass_statistics_hand_worked():
    """The three readings of the paper's 14 % and its 27 %, on made-up pass values."""
    passes = ElementPasses(
        density_kg_m3=np.array([1100.0, 1200.0, 1250.0, 1275.0]),
        peak_power_w=np.array([8.0, 4.0, 2.0, 1.0]),
        final_density_kg_m3=np.array(1260.0),
        initial_density_kg_m3=1000.0,
    )
    stats = pass_statistics(passes)
    relative = np.mean([1100 / 1000, 1200 / 1100, 1250 / 1200, 1275 / 1250]) - 1.0
    assert_allclose(stats.density_rise_relative_pct, 100.0 * relative, rtol=1e-12)
    # Accumulated change 100, 200, 250, 275: growth 100 %, 25 %, 10 %.
    assert_allclose(stats.density_change_growth_pct, 45.0, rtol=1e-12)
    assert_allclose(
        stats.density_change_mean_pct, 100.0 * (100 + 200 + 250 + 275) / 4 / 1000, rtol=1e-12
    )
    assert_allclose(stats.peak_power_drop_pct, -50.0, rtol=1e-12)
    # Rises 100, 100, 50, 25: the largest ratio is 1.
    assert_allclose(stats.largest_rise_ratio, 1.0, rtol=1e-12)


def test_law_arrays_broadcast_like_separate_runs(params):
    """A law with array constants integrates each parameter set as its own scalar run."""
    stress = np.concatenate(
        [np.linspace(0.0, 200e3, 150), np.linspace(200e3, 0.0, 150), np.zeros(200)]
    )
    law = compaction_law(params)
    indices = np.array([0.2e3, 0.4e3])
    both, power_both = integrate_element(
        stress, 1e-3, dataclasses.replace(law, compression_index_kg_m3=indices), 1250.0
    )
    for k, index in enumerate(indices):
        one, power_one = integrate_element(
            stress, 1e-3, dataclasses.replace(law, compression_index_kg_m3=index), 1250.0
        )
        assert_allclose(both[:, k], one, rtol=1e-13)
        assert_allclose(power_both[:, k], power_one, rtol=1e-13)


def test_element_passes_equal_the_history_summary(params):
    streamed = element_passes(params, 6.0)
    summary = element_history(params, 6.0).passes
    assert_allclose(streamed.density_kg_m3, summary.density_kg_m3, rtol=1e-14)
    assert_allclose(streamed.peak_power_w, summary.peak_power_w, rtol=1e-14)
    assert_allclose(streamed.final_density_kg_m3, summary.final_density_kg_m3, rtol=1e-14)


@pytest.mark.parametrize('speed_m_s', SPEEDS_M_S)
def test_density_rise_and_peak_power_decrease_pass_by_pass(results, speed_m_s):
    """Paper 4.1: the density increase and the power of each tire fall as passes accumulate."""
    passes = results.speed_histories[speed_m_s].passes
    assert np.all(passes.density_rise_kg_m3 > 0.0)
    assert np.all(np.diff(passes.density_rise_kg_m3) < 0.0)
    assert np.all(np.diff(passes.peak_power_w) < 0.0)


def test_final_density_decreases_with_speed(results):
    """Paper Fig. 7: a faster vehicle compacts the element less."""
    final = [float(results.speed_histories[v].final_density_kg_m3) for v in SPEEDS_M_S]
    assert np.all(np.diff(final) < 0.0)


def test_final_density_increases_with_saturation(results):
    """Paper Fig. 8: a wetter soil compacts more."""
    final = [float(results.saturation_histories[s].final_density_kg_m3) for s in SATURATIONS_PCT]
    assert np.all(np.diff(final) > 0.0)


def test_final_densities_are_plausible(results, params):
    histories = [*results.speed_histories.values(), *results.saturation_histories.values()]
    final = np.array([float(h.final_density_kg_m3) for h in histories]) / 1e3
    assert np.all(final > params['soil.bulk_density_g_cm3'])
    assert np.all(final < PLAUSIBLE_DENSITY_G_CM3)


# --- lateral bulldozing --------------------------------------------------------------
def test_lateral_displacement_and_power_trends(results):
    """Paper Figs. 9-10: both rise with speed and fall with radius; slide-out is infinite."""
    lat = results.lateral
    for field in (lat.displacement_m, lat.power_w):
        low, high = field[:-1], field[1:]
        assert np.all(high[np.isfinite(low)] > low[np.isfinite(low)])
        assert np.all(np.isinf(high[np.isinf(low)]))
        for row in field:
            assert np.all(np.diff(row[np.isfinite(row)]) < 0.0)
    slid = lat.demand_n >= lat.capacity_n
    assert np.any(slid)
    assert np.all(np.isinf(lat.displacement_m[slid]))
    assert np.all(np.isfinite(lat.displacement_m[~slid]))


def test_lateral_power_grows_as_speed_to_the_fifth_at_low_load(results):
    """P = F j v / l with F ~ v^2 and j ~ F: 1.5 orders of magnitude per doubling (paper 4.2)."""
    lat = results.lateral
    far = np.argmin(np.abs(lat.turn_radius_m - 100.0))
    orders = np.log10(lat.power_w[1:, far] / lat.power_w[:-1, far])
    assert_allclose(orders, 5.0 * math.log10(2.0), atol=0.05)


def test_max_speed_increases_with_radius_and_is_where_demand_meets_capacity(results, params):
    """Paper Fig. 12, and the slide-out speed carries exactly the capacity."""
    lat = results.lateral
    assert np.all(np.diff(lat.max_speed_m_s) > 0.0)
    demand = physics.lateral_force_demand_n(
        params.wheel_load_n, lat.max_speed_m_s, lat.turn_radius_m
    )
    assert_allclose(demand, lat.capacity_n, rtol=1e-12)


def test_displacement_falls_with_sinkage(results):
    """Fig. 11: a deeper rut (taller wall, longer patch) holds the tire with less displacement."""
    assert np.all(np.diff(results.sinkage.displacement_m[0]) < 0.0)


# --- longitudinal bulldozing ---------------------------------------------------------
def test_longitudinal_onset_hand_worked(params):
    """R (1 - cos(45 deg - phi/2)) with R = 0.559 m, phi = 17 deg: 10.96 cm (paper: ~11.5)."""
    expected = 0.559 * (1.0 - math.cos(math.radians(45.0 - 17.0 / 2.0)))
    assert_allclose(longitudinal_onset_m(params), expected, rtol=1e-12)
    assert_allclose(expected, 0.1096, atol=5e-5)


def test_longitudinal_power_zero_below_onset_then_rising(results, params):
    """Paper Fig. 13: no bulldozing below the onset, then more with rut depth and with speed."""
    depth = RUT_DEPTHS_M
    below = depth < longitudinal_onset_m(params)
    v0, v1, v2 = SPEEDS_M_S
    for v in SPEEDS_M_S:
        power = results.longitudinal_power_w[v]
        assert np.all(power[below] == 0.0)
        assert np.all(np.diff(power[~below]) > 0.0)
    deep = ~below
    assert_allclose(
        results.longitudinal_power_w[v2][deep],
        2.0 * results.longitudinal_power_w[v1][deep],
        rtol=1e-12,
    )
    assert_allclose(
        results.longitudinal_power_w[v2][deep],
        4.0 * results.longitudinal_power_w[v0][deep],
        rtol=1e-12,
    )


def test_longitudinal_speed_percentages_in_both_conventions(results):
    """The paper's 50 % / 76 % are the differences relative to the 6 m/s power."""
    assert_allclose(_row(results, 'longitudinal_6_vs_3_rel6_pct').model_value, 50.0, rtol=1e-9)
    assert_allclose(_row(results, 'longitudinal_6_vs_1p5_rel6_pct').model_value, 75.0, rtol=1e-9)
    assert_allclose(_row(results, 'longitudinal_6_vs_3_rel3_pct').model_value, 100.0, rtol=1e-9)
    assert_allclose(
        _row(results, 'longitudinal_6_vs_1p5_rel1p5_pct').model_value, 300.0, rtol=1e-9
    )


def test_longitudinal_power_increases_with_friction_angle(results):
    """Paper Fig. 14: at every rut depth past the 12 deg onset, a larger phi costs more power."""
    angles = sorted(results.friction_power_w)
    power = np.array([results.friction_power_w[phi] for phi in angles])
    deep = power[0] > 0.0
    assert np.any(deep)
    assert np.all(np.diff(power[:, deep], axis=0) > 0.0)


# --- the incumbent -------------------------------------------------------------------
def test_semi_empirical_resistance_hand_worked(results, params):
    """WES N_c and Brixius B_n for one Stryker tire at RCI 552 kPa, by hand."""
    ci, b, d, w = 552e3, 0.279, 1.118, 169e3 / 8.0
    delta, h = params['vehicle.tire_deflection_m'], 0.552
    wes = ci * b * d / w * math.sqrt(delta / h) / (1.0 + b / (2.0 * d))
    brixius = ci * b * d / w * (1.0 + 5.0 * delta / h) / (1.0 + 3.0 * b / d)
    r = results.resistance
    assert_allclose(r['wes_mobility_number'], wes, rtol=1e-12)
    numeric = 552e3 * 0.279 * 1.118 / (169e3 / 8)
    assert_allclose(r['wismer_luth_wheel_numeric'], numeric, rtol=1e-12)
    assert_allclose(r['wismer_luth_resistance_ratio'], 1.2 / numeric + 0.04, rtol=1e-12)
    assert_allclose(r['brixius_mobility_number'], brixius, rtol=1e-12)
    assert_allclose(r['brixius_resistance_ratio'], 1.0 / brixius + 0.04, rtol=1e-12)
    assert 0.0 < r['model_mean_resistance_ratio'] < 1.0
    assert 0.0 < r['model_front_resistance_ratio'] < 1.0


# --- calibration ---------------------------------------------------------------------
def test_defaults_are_the_best_of_their_calibration_neighbourhood(params):
    """The calibrated defaults stay optimal; if the law changes, rerun `--calibrate`."""
    best = calibrate(
        params,
        deflections_m=(0.03, 0.04, 0.05),
        compression_indices_g_cm3=(0.35, 0.40),
        preconsolidation_stresses_kpa=(75.0, 100.0, 125.0),
        saturation_slopes_g_cm3=(0.23, 0.24, 0.25),
    )[0]
    assert best.as_params() == {
        'vehicle.tire_deflection_m': params['vehicle.tire_deflection_m'],
        'soil.compression_index_g_cm3': params['soil.compression_index_g_cm3'],
        'soil.preconsolidation_stress_kpa': params['soil.preconsolidation_stress_kpa'],
        'soil.saturation_slope_g_cm3': params['soil.saturation_slope_g_cm3'],
    }, 'defaults are no longer the calibration optimum: run terrain-soil-paper OUT --calibrate'
    assert math.isfinite(best.score)


def test_calibration_rejects_implausible_densities(params):
    (only,) = calibrate(
        params,
        deflections_m=(0.04,),
        compression_indices_g_cm3=(0.4,),
        preconsolidation_stresses_kpa=(75.0,),
        saturation_slopes_g_cm3=(0.25,),
        max_density_g_cm3=1.0,
    )
    assert only.score == math.inf
    assert only.max_final_density_g_cm3 > 1.0


# --- the sweeps through the sweep executor -------------------------------------------
def _assert_identical(a: Any, b: Any, where: str = 'result') -> None:
    """Assert two plain results equal to the last digit: same keys, dtypes, shapes, bits."""
    if isinstance(a, Mapping):
        assert isinstance(b, Mapping) and list(a) == list(b), where
        for key in a:
            _assert_identical(a[key], b[key], f'{where}[{key!r}]')
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where


def test_the_speed_sweep_on_ray_equals_the_serial_run_exactly(params, results, ray_session):
    """The paper's speed sweep as Ray tasks (2 workers) gives the serial histories bit for bit."""
    tasks = speed_sweep_tasks(params)
    assert [t['speed_m_s'] for t in tasks] == list(SPEEDS_M_S)
    serial = run_tasks(element_task, tasks, serial=True)
    finished: list[int] = []
    on_ray = run_tasks(
        element_task,
        tasks,
        serial=False,
        workers=2,
        on_result=lambda index, _result: finished.append(index),
    )
    assert ray_session.cluster_resources()['CPU'] == 2.0
    assert sorted(finished) == list(range(len(tasks)))
    assert len(on_ray) == len(serial) == len(SPEEDS_M_S)
    for v, one, other in zip(SPEEDS_M_S, serial, on_ray, strict=True):
        _assert_identical(one, other, f'{v} m/s')
        # ... and both are what run_paper used.
        _assert_identical(one, dataclasses.asdict(results.speed_histories[v]), f'{v} m/s')
        _assert_identical(dataclasses.asdict(history_of(other)), other, f'{v} m/s rebuilt')


def test_run_paper_on_ray_gives_the_serial_rows_and_sweeps(params, results, ray_session):
    on_ray = run_paper(params, serial=False, workers=2)
    assert on_ray.rows == results.rows
    for name in ('lateral', 'sinkage'):
        _assert_identical(
            dataclasses.asdict(getattr(on_ray, name)), dataclasses.asdict(getattr(results, name))
        )
    for name in ('saturation_histories', 'speed_histories'):
        for key, history in getattr(results, name).items():
            _assert_identical(
                dataclasses.asdict(getattr(on_ray, name)[key]), dataclasses.asdict(history)
            )
    _assert_identical(on_ray.longitudinal_power_w, results.longitudinal_power_w)
    _assert_identical(on_ray.friction_power_w, results.friction_power_w)


@pytest.mark.parametrize('serial', [True, False], ids=['serial', 'ray'])
def test_a_failed_task_is_reported_then_raised(params, ray_session, serial):
    tasks = [
        {'params': dict(params.values), 'speed_m_s': 1.5},
        {'params': dict(params.values), 'speed_m_s': 1.5, 'saturation_pct': 500.0},
    ]
    reported: dict[int, Any] = {}
    ok, failure = run_tasks(
        element_task, tasks, serial=serial, workers=2, on_result=reported.__setitem__
    )
    assert reported == {0: ok, 1: failure}
    assert not isinstance(ok, TaskFailure)
    assert isinstance(failure, TaskFailure)
    assert isinstance(failure.error, ParamError) and isinstance(failure.cause, ParamError)
    assert failure.reason.startswith('ParamError: soil.saturation_pct = 500.0 is above')
    assert '\n' not in failure.reason and 'File ' not in failure.reason
    with pytest.raises(ParamError, match='soil.saturation_pct'):
        run_checked(element_task, tasks, Execution(serial, workers=2))


def test_no_task_starts_no_ray():
    """Ray is not started for no task: start_ray would refuse 0 workers."""
    assert run_tasks(element_task, [], serial=False, workers=0) == []


# --- the command ---------------------------------------------------------------------
def test_main_writes_every_file(tmp_path, capsys):
    out = tmp_path / 'paper'
    assert main([out]) == 0
    for name in FIGURE_FILES:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE), name
        assert len(data) > 5000, name
    with (out / RESULTS_FILE).open(newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert [row['key'] for row in rows] == EXPECTED_KEYS
    assert all(math.isfinite(float(row['model_value'])) for row in rows)
    table = (out / TABLE_FILE).read_text().splitlines()
    assert table[0] == '| quantity | paper | model | agreement / why |'
    assert len(table) == 2 + len(EXPECTED_KEYS)
    printed = capsys.readouterr().out.splitlines()
    assert sum('wrote fig' in line for line in printed) == len(FIGURE_FILES)


def test_an_interrupted_write_leaves_the_earlier_files_whole(results, tmp_path, monkeypatch):
    """A figure or the table that fails half-way leaves the file of an earlier run as it was."""
    from terrain_soil.paper import figures, table

    first = FIGURE_FILES[0]
    (tmp_path / first).write_bytes(b'earlier figure')
    (tmp_path / RESULTS_FILE).write_text('earlier table')

    def half_then_fail(path):
        path.write_bytes(b'half a figure')
        raise OSError(28, 'No space left on device')

    monkeypatch.setattr(figures, 'figure_drawers', lambda _results: {first: half_then_fail})
    with pytest.raises(OSError):
        figures.write_figures(results, tmp_path)

    def half_csv(path, _rows):
        path.write_text('half a table')
        raise KeyboardInterrupt

    monkeypatch.setattr(table, 'write_csv', half_csv)
    with pytest.raises(KeyboardInterrupt):
        table.write_table(results.rows, tmp_path)
    assert (tmp_path / first).read_bytes() == b'earlier figure'
    assert (tmp_path / RESULTS_FILE).read_text() == 'earlier table'
    # The markdown table was whole, so it was renamed into place; no temporary file is left.
    assert (tmp_path / TABLE_FILE).read_text().startswith('| quantity |')
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([first, RESULTS_FILE, TABLE_FILE])


@pytest.mark.parametrize(
    'text',
    ['vehicle: [unclosed\n', 'soil:\n  no_such_parameter: 1.0\n', 'soil:\n  cohesion_kpa: -5.0\n'],
)
def test_main_rejects_a_bad_parameter_file(tmp_path, capsys, text):
    yaml_path = tmp_path / 'bad.yaml'
    yaml_path.write_text(text)
    assert main([tmp_path / 'out', '--params', yaml_path]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert 'Traceback' not in err
    assert not (tmp_path / 'out').exists()


def test_main_rejects_an_unwritable_out_dir(tmp_path, capsys):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    assert main([blocker / 'out']) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert 'Traceback' not in err
