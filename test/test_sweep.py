"""
``terrain-soil-sweep``: cases on Ray equal ``terrain-soil-eval`` runs, resume, failures, refusals.

The cases drive the first 2.5 s of the figure-eight scenario on a 10 cm grid, so that
one evaluation takes well under a second; one local Ray session with 2 workers is
shared by the module (Ray takes seconds to start) and shut down after it.
"""

from __future__ import annotations

from collections.abc import Iterator
import json
from pathlib import Path
import shutil
from typing import Any

import numpy as np
from numpy.testing import assert_allclose
import pyarrow.parquet as pq
import pytest
from terrain_soil.bag import cli as eval_cli
from terrain_soil.core.params import params_yaml
from terrain_soil.core.results import MECHANISMS
from terrain_soil.demo import vehicle as demo_vehicle
from terrain_soil.sweep import cli as sweep_cli
from terrain_soil.sweep.engine import CASES_DIR, run_sweep
from terrain_soil.sweep.errors import SweepError
from terrain_soil.sweep.results import CSV_NAME, MARKER_NAME, PARQUET_NAME, read_rows, write_rows
from terrain_soil.sweep.runner import case_params, start_ray
from terrain_soil.sweep.spec import load_spec, parse_spec
import yaml

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 2.5
SPEC: dict[str, Any] = {
    'scenario': 'figure_eight',
    'params': str(ROOT / 'config' / 'stryker_cl.yaml'),
    'duration_s': DURATION_S,
    'set': {'grid.resolution_m': 0.1},
    'grid': {
        'soil.cohesion_kpa': [15.0, 27.4],
        'soil.saturation_pct': [30.0, 50.0, 70.0],
    },
}
# Row columns copied from summary.json, compared to the last digit.
SUMMARY_COLUMNS = (
    'energy_j',
    'energy_per_distance_j_m',
    'distance_m',
    'duration_s',
    'peak_power_w',
    'mean_power_w',
    'max_sinkage_m',
    'min_slide_out_margin',
    'steps',
    'stale_steps',
)


def _write_spec(folder: Path, tree: dict[str, Any], name: str = 'spec.yaml') -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


@pytest.fixture(scope='module')
def ray_session() -> Iterator[Any]:
    """Yield the module's local Ray session (2 workers), shut down after the module."""
    ray = start_ray(None, 2)
    yield ray
    ray.shutdown()


@pytest.fixture(scope='module')
def ray_sweep(ray_session: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Return the folder of the 2 x 3 sweep run on Ray with 2 workers."""
    folder = tmp_path_factory.mktemp('ray_sweep')
    spec = load_spec(_write_spec(folder, SPEC))
    result = run_sweep(spec, folder / 'out', workers=2, progress=None)
    assert (result.ok, result.failed, result.cases) == (6, 0, 6)
    return folder / 'out'


def test_a_local_ray_session_stays_on_loopback(ray_session: Any) -> None:
    nodes = ray_session.nodes()
    assert [n['NodeManagerAddress'] for n in nodes] == ['127.0.0.1']
    assert ray_session.cluster_resources()['CPU'] == 2.0


def test_a_ray_sweep_equals_serial_terrain_soil_eval_runs(ray_sweep: Path, tmp_path: Path) -> None:
    rows = read_rows(ray_sweep)
    assert [r['case'] for r in rows] == list(range(6))
    assert [(r['soil.cohesion_kpa'], r['soil.saturation_pct']) for r in rows] == [
        (c, s) for c in (15.0, 27.4) for s in (30.0, 50.0, 70.0)
    ]
    # The input bag as terrain_soil_demo_vehicle --write-bag writes it.
    bag = tmp_path / 'figure_eight'
    argv = ['--scenario', 'figure_eight', '--duration-s', str(DURATION_S), '--write-bag']
    assert demo_vehicle.main([*argv, str(bag)]) == 0
    spec = load_spec(_write_spec(tmp_path, SPEC))
    for row, case in zip(rows, spec.cases()):
        assert row['case_id'] == case.case_id and row['status'] == 'ok'
        params_file = tmp_path / f'{case.index}.yaml'
        params_file.write_text(params_yaml(case_params(spec.base, case.values).values))
        out = tmp_path / f'eval_{case.index}'
        argv = [str(bag), '--params', str(params_file), '--out', str(out), '--no-plots']
        assert eval_cli.main(argv) == 0
        summary = json.loads((out / 'summary.json').read_text())
        for column in SUMMARY_COLUMNS:
            assert row[column] == summary[column], column
        for m in MECHANISMS:
            assert row[f'energy_{m}_j'] == summary['energy_by_mechanism_j'][m]
        # The case's own summary.json is the command's, but for the bag's folder name.
        kept = json.loads((ray_sweep / CASES_DIR / case.case_id / 'summary.json').read_text())
        assert {**kept, 'bag': None} == {**summary, 'bag': None}
        wheels = np.genfromtxt(out / 'wheels.csv', delimiter=',', names=True, dtype=None)
        assert_allclose(row['mean_sinkage_m'], wheels['sinkage_m'].mean(), rtol=0, atol=1e-6)


def test_the_csv_holds_the_parquet_values_to_the_last_digit(ray_sweep: Path) -> None:
    rows = pq.read_table(ray_sweep / PARQUET_NAME).to_pylist()
    lines = (ray_sweep / CSV_NAME).read_text().splitlines()
    header = lines[0].split(',')
    assert header[:5] == ['case', 'case_id', 'drive', 'soil.cohesion_kpa', 'soil.saturation_pct']
    for row, line in zip(rows, lines[1:]):
        cells = dict(zip(header, line.split(',')))
        assert float(cells['energy_j']) == row['energy_j']
        assert float(cells['max_sinkage_m']) == row['max_sinkage_m']
        assert cells['status'] == 'ok' and cells['reason'] == ''
    assert (ray_sweep / 'sweep_axes.png').is_file()
    assert (ray_sweep / 'sweep_heatmap.png').is_file()


def test_a_resumed_sweep_runs_only_the_cases_not_done(
    ray_session: Any, ray_sweep: Path, tmp_path: Path
) -> None:
    out = tmp_path / 'out'
    shutil.copytree(ray_sweep, out)
    before = read_rows(out)
    # Cases 1 and 4 lost (as after a crash), case 2 failed earlier: those three run again.
    failed = {**before[2], 'status': 'failed', 'reason': 'worker lost', 'energy_j': None}
    kept = [before[0], failed, before[3], before[5]]
    names = pq.read_table(out / PARQUET_NAME).column_names
    write_rows(out, kept, names)
    stamps = {
        r['case_id']: (out / CASES_DIR / r['case_id'] / 'summary.json').stat().st_mtime_ns
        for r in before
    }
    spec = load_spec(_write_spec(tmp_path, SPEC))
    result = run_sweep(spec, out, workers=2, progress=None)
    assert (result.ok, result.failed, result.skipped) == (6, 0, 3)
    after = read_rows(out)
    assert [r['case_id'] for r in after] == [r['case_id'] for r in before]
    for k in (0, 3, 5):
        assert after[k] == before[k]  # not recomputed: even the wall time is the earlier one
        summary = out / CASES_DIR / before[k]['case_id'] / 'summary.json'
        assert summary.stat().st_mtime_ns == stamps[before[k]['case_id']]
    for k in (1, 2, 4):
        assert {**after[k], 'wall_time_s': 0} == {**before[k], 'wall_time_s': 0}


def test_a_sweep_stopped_after_k_cases_resumes_from_the_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tree = {**SPEC, 'grid': {'soil.cohesion_kpa': [15.0, 27.4]}}
    spec_path = _write_spec(tmp_path, tree)
    out = tmp_path / 'out'
    argv = [str(spec_path), '--out', str(out), '--serial', '--no-plots']
    assert sweep_cli.main([*argv, '--limit', '1']) == 0
    first = read_rows(out)
    assert [r['case'] for r in first] == [0]
    assert '1 cases to do' in capsys.readouterr().out
    assert sweep_cli.main(argv) == 0
    captured = capsys.readouterr()
    assert captured.err.count('case ') == 1  # only the case left ran
    assert '2 ok, 0 failed of 2 cases (1 done by an earlier run)' in captured.out
    rows = read_rows(out)
    assert rows[0] == first[0] and [r['status'] for r in rows] == ['ok', 'ok']
    assert sweep_cli.main(argv) == 0  # all done: nothing runs
    assert capsys.readouterr().err == ''


def test_a_failing_case_is_recorded_and_the_others_finish(
    ray_session: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / 'not_a_bag').mkdir()
    (tmp_path / 'not_a_bag' / 'notes.txt').write_text('no bag here\n')
    base = load_spec(_write_spec(tmp_path, SPEC, 'base.yaml')).base
    (tmp_path / 'params.yaml').write_text(
        params_yaml(base.replace({'wrench_rate_hz': 50.0}).values)
    )
    tree = {
        **SPEC,
        'bag': 'not_a_bag',
        'params': 'params.yaml',
        # Each value is valid with the base; update 50 Hz with wrenches at 100 Hz is not.
        'grid': {'update_rate_hz': [100.0, 50.0], 'wrench_rate_hz': [50.0, 100.0]},
    }
    spec_path = _write_spec(tmp_path, tree)
    assert sweep_cli.main([str(spec_path), '--out', str(tmp_path / 'out'), '--no-plots']) == 1
    assert '3 ok, 5 failed of 8 cases' in capsys.readouterr().out
    rows = read_rows(tmp_path / 'out')
    assert [r['drive'] for r in rows] == ['bag:not_a_bag'] * 4 + ['scenario:figure_eight'] * 4
    by_case = {(r['drive'], r['update_rate_hz'], r['wrench_rate_hz']): r for r in rows}
    # The bag is refused by the evaluator in a Ray task, the rates by the schema beforehand.
    not_a_bag = by_case['bag:not_a_bag', 100.0, 50.0]
    assert not_a_bag['status'] == 'failed' and 'metadata.yaml' in not_a_bag['reason']
    for drive in ('bag:not_a_bag', 'scenario:figure_eight'):
        bad_rate = by_case[drive, 50.0, 100.0]
        assert bad_rate['status'] == 'failed' and 'exceeds update_rate_hz' in bad_rate['reason']
        assert bad_rate['energy_j'] is None
    ok = [r for r in rows if r['status'] == 'ok']
    assert len(ok) == 3 and all(r['drive'] == 'scenario:figure_eight' for r in ok)
    assert all(r['energy_j'] > 0.0 and r['reason'] == '' for r in ok)
    assert all('\n' not in r['reason'] for r in rows)


@pytest.mark.parametrize(
    ('change', 'message'),
    [
        ({'grdi': {}}, 'grdi: unknown key'),
        (
            {'grid': {'soil.cohesion': [1.0]}},
            "grid.soil.cohesion: unknown parameter 'soil.cohesion'",
        ),
        ({'grid': {'soil.cohesion_kpa': ['soft']}}, 'grid.soil.cohesion_kpa: soil.cohesion_kpa'),
        ({'grid': {'soil.saturation_pct': [130.0]}}, 'grid.soil.saturation_pct: '),
        ({'grid': {'soil.cohesion_kpa': 15.0}}, 'grid.soil.cohesion_kpa: expected a non-empty'),
        ({'scenario': 'figure_nine'}, "scenario: unknown scenario 'figure_nine'"),
        ({'scenario': None}, 'scenario: expected a name'),
        ({'keep': 'everything'}, 'keep: expected one of summary, csv, all'),
        ({'duration_s': -1.0}, 'duration_s: must be a positive number'),
        ({'samples': {'n': 3, 'ranges': {'soil.cohesion_kpa': [10.0, 20.0]}}}, 'samples.seed'),
        (
            {'samples': {'n': 3, 'seed': 1, 'ranges': {'soil.friction_angle_deg': [30.0, 20.0]}}},
            'samples.ranges.soil.friction_angle_deg: low must be below high',
        ),
        ({'params': 'missing.yaml'}, 'params: parameter file'),
    ],
)
def test_spec_errors_are_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], change: dict[str, Any], message: str
) -> None:
    spec_path = _write_spec(tmp_path, {**SPEC, **change})
    assert sweep_cli.main([str(spec_path), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('terrain-soil-sweep: error: ') and err.count('\n') == 1, err
    assert message in err
    assert not (tmp_path / 'out').exists()


def test_a_foreign_out_folder_is_refused_and_left_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / 'mine'
    out.mkdir()
    (out / 'results.csv').write_text('my own results\n')
    spec_path = _write_spec(tmp_path, SPEC)
    assert sweep_cli.main([str(spec_path), '--out', str(out), '--serial']) == 2
    err = capsys.readouterr().err
    assert 'holds files terrain-soil-sweep did not write' in err and err.count('\n') == 1
    assert sorted(p.name for p in out.iterdir()) == ['results.csv']
    assert (out / 'results.csv').read_text() == 'my own results\n'
    assert not (out / MARKER_NAME).exists()


def test_samples_are_seeded_draws_within_their_ranges() -> None:
    tree = {
        'scenario': ['figure_eight', 'short_straight'],
        'grid': {'soil.cohesion_kpa': [15.0, 27.4]},
        'samples': {'n': 4, 'seed': 7, 'ranges': {'soil.friction_angle_deg': [20.0, 35.0]}},
    }
    cases = parse_spec(tree, root=ROOT).cases()
    assert len(cases) == 2 * 2 * 4
    assert [c.case_id for c in cases] == [c.case_id for c in parse_spec(tree, root=ROOT).cases()]
    assert len({c.case_id for c in cases}) == len(cases)
    angles = [c.values['soil.friction_angle_deg'] for c in cases]
    assert all(20.0 <= a <= 35.0 for a in angles)
    assert angles[:4] == angles[4:8]  # the same draws at every grid point and drive
    reseeded = {**tree, 'samples': {**tree['samples'], 'seed': 8}}
    assert [c.values for c in parse_spec(reseeded, root=ROOT).cases()] != [c.values for c in cases]
    with pytest.raises(SweepError, match='soil.cohesion_kpa is on the grid too'):
        parse_spec(
            {**tree, 'samples': {**tree['samples'], 'ranges': {'soil.cohesion_kpa': [1.0, 2.0]}}},
            root=ROOT,
        )


def test_the_example_spec_is_valid() -> None:
    spec = load_spec(ROOT / 'config' / 'sweep_example.yaml')
    assert [d.label for d in spec.drives] == ['scenario:figure_eight']
    assert spec.axes == ['soil.cohesion_kpa', 'soil.saturation_pct']
    assert len(spec.cases()) == 6
