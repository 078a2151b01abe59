"""Tests of the demo convoy: its geometry (no ROS), its tables, and a live convoy run."""

from __future__ import annotations

import json
import math
from pathlib import Path
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose
import pytest
from terrain_soil.bag.reader import read_output_bag
from terrain_soil.core.params import TerrainParams
from terrain_soil.demo import vehicle as demo_vehicle
from terrain_soil.demo.convoy import CONVOY_GAP_M, convoy_names, convoy_plan
from terrain_soil.demo.convoy_run import _path_gaps_m, format_convoy_table
from terrain_soil.demo.scenarios import get_scenario, run_scenario, ScenarioError
from terrain_soil.demo.vehicles import get_vehicle, load_demo_params

BIN = Path(sys.executable).parent
RATE_HZ = 100.0


@pytest.fixture(scope='module')
def stryker() -> TerrainParams:
    return load_demo_params(get_vehicle('stryker').params_path)


def _drive(member, params: TerrainParams) -> dict[str, np.ndarray]:
    """Kinematic samples of one member, with the path driven from its start (|v| dt)."""
    samples = list(
        run_scenario(member.scenario, params, rate_hz=RATE_HZ, start_pose=member.start_pose)
    )
    v = np.abs([s.vx_m_s for s in samples])
    s = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / RATE_HZ)))
    return {
        'x_m': np.array([p.x_m for p in samples]),
        'y_m': np.array([p.y_m for p in samples]),
        'yaw_rad': np.array([p.yaw_rad for p in samples]),
        'path_m': member.path_start_m + s,
    }


def test_the_convoy_is_lead_v2_v3_v4_and_refuses_other_sizes() -> None:
    assert convoy_names(4) == ['lead', 'v2', 'v3', 'v4']
    for bad in (0, 1, 99):
        with pytest.raises(ScenarioError, match='--convoy'):
            convoy_names(bad)


def test_the_vehicles_start_25_m_apart_behind_the_start_on_the_first_leg_s_tangent() -> None:
    plan = get_scenario('figure_eight')
    members = convoy_plan(plan, 4)
    assert [m.name for m in members] == ['lead', 'v2', 'v3', 'v4']
    yaw = 0.3
    turned = convoy_plan(plan, 4, start_pose=(2.0, -1.0, yaw))
    for k, (m, t) in enumerate(zip(members, turned)):
        assert m.path_start_m == -k * CONVOY_GAP_M
        assert_allclose(m.start_pose, (-k * CONVOY_GAP_M, 0.0, 0.0), atol=1e-12)
        assert_allclose(
            t.start_pose,
            (2.0 - k * CONVOY_GAP_M * math.cos(yaw), -1.0 - k * CONVOY_GAP_M * math.sin(yaw), yaw),
            atol=1e-12,
        )
        # Everyone drives the whole figure-eight and the same length: approach + it + exit.
        assert m.scenario.legs[(1 if k else 0):][: len(plan.legs)] == plan.legs
        stop_m = 4.5**2 / (2.0 * plan.decel_m_s2) + 1.0
        assert_allclose(m.scenario.length_m, plan.length_m + 3 * CONVOY_GAP_M + stop_m)


def test_the_followers_drive_the_leader_s_path_25_m_behind_it(stryker: TerrainParams) -> None:
    members = convoy_plan(get_scenario('figure_eight'), 4)
    tracks = [_drive(m, stryker) for m in members]
    # One clock, one speed plan: the same number of samples, and gaps of 25 m at every one.
    assert len({len(t['x_m']) for t in tracks}) == 1
    for ahead, behind in zip(tracks, tracks[1:]):
        assert_allclose(ahead['path_m'] - behind['path_m'], CONVOY_GAP_M, atol=1e-6)
    lead = tracks[0]
    for k, track in enumerate(tracks[1:], start=1):
        # Where the leader has been (its whole figure-eight), the follower is on its track:
        # at the same path position the same pose (interpolated along the leader's path).
        on = (track['path_m'] >= 0.0) & (track['path_m'] <= lead['path_m'][-1] - 1e-9)
        assert on.sum() > 0.5 * len(on)
        for key in ('x_m', 'y_m', 'yaw_rad'):
            assert_allclose(
                track[key][on],
                np.interp(track['path_m'][on], lead['path_m'], lead[key]),
                atol=0.01,
            )
        # Before it, the approach: straight along the first leg, behind the start.
        before = track['path_m'] < 0.0
        assert_allclose(track['y_m'][before], 0.0, atol=1e-9)
        assert np.all(track['x_m'][before] < 0.0)


def test_a_convoy_refuses_a_scenario_with_stops_or_speed_changes() -> None:
    with pytest.raises(ScenarioError, match='one speed'):
        convoy_plan(get_scenario('straight_passes'), 4)
    with pytest.raises(ScenarioError, match='gap'):
        convoy_plan(get_scenario('figure_eight'), 4, gap_m=0.0)


def test_path_gaps_integrate_the_odometry_speed_at_the_shared_stamps() -> None:
    stamps = np.arange(0, 2_000_000_000, 20_000_000)
    odometry = {
        'lead': [(int(t), 0.0, 0.0, 2.0) for t in stamps],
        # 0.5 m/s slower: the gap grows from 10 m by 0.5 m/s over the 1.98 s shared.
        'v2': [(int(t), 0.0, 0.0, 1.5) for t in stamps] + [(3_000_000_000, 0.0, 0.0, 9.0)],
    }
    ((low, high),) = _path_gaps_m(odometry, [0.0, -10.0])
    assert_allclose((low, high), (10.0, 10.0 + 0.5 * 1.98), atol=1e-9)


def test_the_convoy_table_has_one_line_per_vehicle() -> None:
    row = {
        'energy_j': 2000.0,
        'energy_by_mechanism_j': {'compaction': 1500.0},
        'distance_m': 10.0,
        'energy_per_distance_j_m': 200.0,
        'compaction_per_distance_j_m': 150.0,
        'compaction_share': 0.75,
    }
    lines = format_convoy_table({'lead': row, 'v2': row}).splitlines()
    assert lines[0].split()[:3] == ['vehicle', 'distance', 'm']
    assert [line.split()[0] for line in lines[2:]] == ['lead', 'v2']
    assert lines[2].split()[1:] == ['10.0', '2.00', '200', '1.50', '75.0', '150']


def test_the_demo_vehicle_refuses_a_convoy_bag_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert demo_vehicle.main(['--convoy', '4', '--write-bag', str(tmp_path / 'b')]) == 2
    assert demo_vehicle.main(['--convoy', '4', '--scenario', 'straight_passes']) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 2 and all('error' in e for e in errors)


def test_terrain_soil_demo_refuses_a_convoy_of_one_in_one_line() -> None:
    proc = subprocess.run(
        [str(BIN / 'terrain-soil-demo'), '--convoy', '1', '--out', '/nonexistent/x'],
        capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and '--convoy' in proc.stderr


# --- the live convoy --------------------------------------------------------------------
def test_a_short_live_convoy_reports_each_vehicle_and_the_follower_rolls_in_the_rut(
    tmp_path: Path, stryker: TerrainParams
) -> None:
    out = tmp_path / 'convoy'
    names = ['lead', 'v2', 'v3']
    proc = subprocess.run(
        [
            str(BIN / 'terrain-soil-demo'), '--out', str(out), '--convoy', '3',
            '--convoy-gap-m', '8', '--scenario', 'short_straight', '--timeout-s', '60',
        ],
        capture_output=True, text=True, timeout=85,
    )
    assert proc.returncode == 0, proc.stderr + proc.stdout
    table = proc.stdout.splitlines()
    for name in names:
        # Its row of the energy table: the name, then six numbers.
        rows = [line for line in table if line.split()[:1] == [name]]
        assert len(rows) == 1, proc.stdout
        assert len(rows[0].split()) == 7
    summary = json.loads((out / 'summary.json').read_text())
    # The section the evaluator writes too (report.fleet_log.vehicles_section).
    assert summary['vehicles']['names'] == names
    vehicles = summary['vehicles']['per_vehicle']
    assert list(vehicles) == names
    for v in vehicles.values():
        assert v['distance_m'] > 10.0 and v['energy_j'] > 0.0 and v['max_sinkage_m'] > 0.0
        assert set(v['energy_by_mechanism_j']) >= {'compaction', 'shear'}
    # Behind the leader the followers compact soil it compacted already: less per metre.
    lead = vehicles['lead']['compaction_per_distance_j_m']
    assert vehicles['v2']['compaction_per_distance_j_m'] < 0.95 * lead
    assert vehicles['v3']['compaction_per_distance_j_m'] < 0.95 * lead
    for low, high in summary['convoy']['gap_range_m'].values():
        assert 7.0 < low <= high < 9.0
    messages = read_output_bag(out / 'outputs')
    for name in names:
        snapshots = messages[f'/terrain_soil/{name}/wheels/snapshot']
        assert len(snapshots) == vehicles[name]['steps']
        assert len(messages[f'/terrain_soil/{name}/vehicle']) == len(snapshots)
        assert len(messages[f'/terrain_soil/{name}/wheels/wheel_1l/wrench']) > 100
    header, first = (out / 'wheels.csv').read_text().splitlines()[:2]
    assert header.split(',')[1] == 'wheel' and first.split(',')[1] == 'lead/wheel_1l'
    wheels = {line.split(',')[1] for line in (out / 'wheels.csv').read_text().splitlines()[1:]}
    assert wheels == {f'{n}/{w}' for n in names for w in stryker.wheel_names}
