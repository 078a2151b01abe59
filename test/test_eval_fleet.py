"""
terrain-soil-eval with several vehicles in one bag (issue 13, section 1).

With ``vehicles.names`` in the parameters the evaluator reads each vehicle's
``/<name>/joint_states`` and ``/<name>/odom``, steps them on one soil, and writes each
vehicle's output topics, wheels.csv over all wheels as ``<vehicle>/<wheel>`` and a
``vehicles`` section of summary.json. A follower on the leader's track drives in its
ruts; a fleet of one named vehicle gives the energies of the unnamed one.
"""

from __future__ import annotations

import csv
import dataclasses
import heapq
import json
from pathlib import Path

from numpy.testing import assert_allclose
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from terrain_soil.bag import evaluate
from terrain_soil.bag.cli import main
from terrain_soil.bag.evaluate import evaluate_bag
from terrain_soil.bag.reader import bag_topics, iter_messages
from terrain_soil.bag.typestore import jazzy_typestore
from terrain_soil.bag.writer import write_input_bag
from terrain_soil.core.params import default_values, params_yaml, TerrainParams
from terrain_soil.demo.scenarios import Leg, run_scenario, Scenario

RATE_HZ = 50.0
SPEED_M_S = 3.0
GAP_M = 10.0
# The leader's straight; the follower, 10 m behind, drives its first 16 m in the ruts.
STRAIGHT = Scenario('fleet_straight', 'a 26 m straight at 3 m/s', (Leg(26.0, 0.0, SPEED_M_S),))
VALUES = {'grid.resolution_m': 0.1, 'update_rate_hz': RATE_HZ, 'wrench_rate_hz': 25.0}
VEHICLES = ('lead', 'follower')


def _params_file(folder: Path, **extra: object) -> Path:
    values = {**default_values(), **VALUES, **extra}
    path = folder / 'params.yaml'
    path.write_text(params_yaml(values))
    return path


def _merge(out: Path, bags: list[Path]) -> Path:
    """Write the messages of several bags into one, in receive order."""
    typestore = jazzy_typestore()
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {}
        for topic, msgtype, t_ns, raw in heapq.merge(
            *(iter_messages(b) for b in bags), key=lambda m: m[2]
        ):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=typestore)
            writer.write(conns[topic], t_ns, raw)
    return out


def _convoy_samples(params: TerrainParams) -> tuple[list, list]:
    """
    Return the leader's drive and the follower's: the same track, 10 m behind at speed.

    The follower drives the leader's samples later by the time the leader takes for
    10 m at cruise speed, from its start on (before it, it is not on the track) until
    the leader's last sample: it never stands where the leader is.
    """
    delay = int(round(GAP_M / SPEED_M_S * RATE_HZ))
    lead = list(run_scenario(STRAIGHT, params, rate_hz=RATE_HZ))
    follower = [
        dataclasses.replace(behind, time_s=now.time_s)
        for behind, now in zip(lead, lead[delay:])
    ]
    return lead, follower


@pytest.fixture(scope='module')
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp('fleet')


@pytest.fixture(scope='module')
def stryker() -> TerrainParams:
    return TerrainParams.from_mapping(VALUES)


@pytest.fixture(scope='module')
def convoy_bag(folder: Path, stryker: TerrainParams) -> Path:
    lead, follower = _convoy_samples(stryker)
    parts = [
        write_input_bag(
            folder / f'part_{name}',
            samples,
            stryker,
            joint_topic=f'/{name}/joint_states',
            odom_topic=f'/{name}/odom',
        )
        for name, samples in zip(VEHICLES, (lead, follower))
    ]
    return _merge(folder / 'convoy', parts)


@pytest.fixture(scope='module')
def fleet_params(folder: Path) -> Path:
    return _params_file(
        folder, **{'vehicles.names': list(VEHICLES), 'vehicles.params_files': ['']}
    )


@pytest.fixture(scope='module')
def convoy_out(folder: Path, convoy_bag: Path, fleet_params: Path) -> Path:
    out = folder / 'convoy_eval'
    code = main([str(convoy_bag), '--params', str(fleet_params), '--out', str(out)])
    assert code == 0
    return out


def test_follower_drives_in_the_ruts(convoy_out: Path) -> None:
    summary = json.loads((convoy_out / 'summary.json').read_text())
    per = summary['vehicles']['per_vehicle']
    assert list(per) == ['lead', 'follower']
    per_m = {}
    assert per['lead']['distance_m'] == pytest.approx(STRAIGHT.length_m, rel=0.02)
    assert per['follower']['distance_m'] > STRAIGHT.length_m - GAP_M - 1.0
    for name, v in per.items():
        per_m[name] = v['energy_by_mechanism_j']['compaction'] / v['distance_m']
    # The leader compacts fresh soil; the follower drives on what it compacted.
    assert per_m['follower'] < 0.8 * per_m['lead'], per_m


def test_vehicle_energies_add_to_the_total(convoy_out: Path) -> None:
    summary = json.loads((convoy_out / 'summary.json').read_text())
    vehicles = summary['vehicles']
    per = vehicles['per_vehicle'].values()
    assert_allclose(sum(v['energy_j'] for v in per), summary['energy_j'], atol=0.01)
    assert_allclose(vehicles['total']['energy_j'], summary['energy_j'], atol=0.01)
    for mechanism, energy_j in summary['energy_by_mechanism_j'].items():
        assert_allclose(
            sum(v['energy_by_mechanism_j'][mechanism] for v in per), energy_j, atol=0.01
        )
    assert_allclose(summary['distance_m'], sum(v['distance_m'] for v in per), atol=1e-3)
    assert summary['topics']['follower'] == {
        'joint_states': '/follower/joint_states',
        'odometry': '/follower/odom',
        'pose': '',
    }


def test_wheels_csv_names_vehicle_and_wheel(
    convoy_out: Path, stryker: TerrainParams
) -> None:
    with open(convoy_out / 'wheels.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    names = list(dict.fromkeys(row['wheel'] for row in rows))
    wheels = stryker.wheel_names
    assert names == [f'{v}/{w}' for v in VEHICLES for w in wheels]
    assert names[0] == 'lead/wheel_1l' and names[-1] == 'follower/wheel_4r'
    # One row per (tick, wheel).
    summary = json.loads((convoy_out / 'summary.json').read_text())
    assert len(rows) == summary['steps'] * len(names)


def test_output_bag_has_each_vehicles_topics(
    convoy_out: Path, stryker: TerrainParams
) -> None:
    topics = bag_topics(convoy_out / 'outputs')
    for name in VEHICLES:
        assert topics[f'/terrain_soil/{name}/vehicle'][1] > 0
        assert topics[f'/terrain_soil/{name}/wheels/snapshot'][1] > 0
        assert topics[f'/terrain_soil/{name}/layout'][1] == 1
        for wheel in stryker.wheel_names:
            assert topics[f'/terrain_soil/{name}/wheels/{wheel}/wrench'][1] > 0
    assert '/terrain_soil/vehicle' not in topics
    assert '/terrain_soil/soil_map' in topics


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert 'Traceback' not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_missing_vehicle_topic_is_refused(
    folder: Path, convoy_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sub = folder / 'three'
    sub.mkdir()
    params = _params_file(
        sub, **{'vehicles.names': ['lead', 'follower', 'third'], 'vehicles.params_files': ['']}
    )
    line = _refused(capsys, [convoy_bag, '--params', params, '--out', sub / 'out'])
    assert 'vehicle third' in line and '/third/joint_states' in line
    # It says what the bag holds.
    assert '/lead/joint_states' in line and '/follower/odom' in line
    assert not (sub / 'out').exists()


@pytest.mark.parametrize(
    'flag', [['--joint-topic', '/lead/joint_states'], ['--odom-topic', '/lead/odom']]
)
def test_one_vehicle_topic_flags_are_refused_with_a_fleet(
    folder: Path,
    convoy_bag: Path,
    fleet_params: Path,
    capsys: pytest.CaptureFixture[str],
    flag: list[str],
) -> None:
    out = folder / f'flag{flag[0]}'
    line = _refused(capsys, [convoy_bag, '--params', fleet_params, '--out', out, *flag])
    assert flag[0] in line and 'vehicles.names' in line
    assert not out.exists()


def test_urdf_is_refused_with_a_fleet(
    folder: Path, convoy_bag: Path, fleet_params: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf = folder / 'some.urdf'
    urdf.write_text('<robot name="x"/>')
    line = _refused(
        capsys, [convoy_bag, '--params', fleet_params, '--out', folder / 'u', '--urdf', urdf]
    )
    assert '--urdf' in line and 'vehicle.urdf_file' in line


def test_cli_prints_one_line_per_vehicle(
    folder: Path, convoy_bag: Path, fleet_params: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = folder / 'printed'
    argv = [str(convoy_bag), '--params', str(fleet_params), '--out', str(out), '--no-plots']
    assert main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    summary = json.loads((out / 'summary.json').read_text())
    for name in VEHICLES:
        v = summary['vehicles']['per_vehicle'][name]
        line = f'  {name}: {v["distance_m"]:.2f} m driven, {1e-3 * v["energy_j"]:.2f} kJ'
        assert any(p.startswith(line) for p in printed), printed


def test_fleet_of_one_matches_the_unnamed_vehicle(folder: Path, stryker: TerrainParams) -> None:
    samples, _ = _convoy_samples(stryker)
    unnamed = write_input_bag(folder / 'solo', samples, stryker)
    named = write_input_bag(
        folder / 'solo_lead',
        samples,
        stryker,
        joint_topic='/lead/joint_states',
        odom_topic='/lead/odom',
    )
    one = evaluate_bag(unnamed, stryker, folder / 'solo_eval', plots=False).summary
    lead = stryker.replace({'vehicles.names': ['lead']})
    fleet = evaluate_bag(named, lead, folder / 'solo_lead_eval', plots=False).summary
    assert fleet['steps'] == one['steps']
    assert_allclose(fleet['energy_j'], one['energy_j'], rtol=1e-9)
    assert fleet['energy_by_mechanism_j'] == pytest.approx(one['energy_by_mechanism_j'])
    assert_allclose(fleet['max_sinkage_m'], one['max_sinkage_m'], rtol=1e-9)
    own = fleet['vehicles']['per_vehicle']['lead']
    assert_allclose(own['energy_j'], one['energy_j'], rtol=1e-9)
    assert_allclose(own['distance_m'], one['distance_m'], rtol=1e-9)
    for wheel, values in one['per_wheel'].items():
        assert_allclose(fleet['per_wheel'][f'lead/{wheel}']['energy_j'], values['energy_j'])


def test_fleet_bag_is_the_same_from_the_writer_process(
    folder: Path,
    convoy_bag: Path,
    fleet_params: Path,
    convoy_out: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # Without fork the evaluator writes in-process (OutputBagWriter): the same bytes.
    monkeypatch.setattr(evaluate.multiprocessing, 'get_all_start_methods', lambda: ['spawn'])
    out = folder / 'in_process'
    assert main([str(convoy_bag), '--params', str(fleet_params), '--out', str(out)]) == 0
    for name in ('outputs/outputs.mcap', 'wheels.csv', 'summary.json'):
        assert (out / name).read_bytes() == (convoy_out / name).read_bytes(), name
