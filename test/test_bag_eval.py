"""
Tests of terrain-soil-eval on bags written here and on the real recording.

The bags written here cover both storages and messy cases.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
import pty
import select
import sqlite3
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from terrain_soil.bag.cli import main
from terrain_soil.bag.evaluate import _Progress, evaluate_bag
from terrain_soil.bag.reader import bag_topics, iter_messages, read_bag_metadata, read_output_bag
from terrain_soil.bag.typestore import jazzy_typestore, message_types
from terrain_soil.bag.writer import BackgroundBagWriter, OutputBagWriter, write_input_bag
from terrain_soil.bridge.loop import wrench_wheels
from terrain_soil.bridge.soil_map import SoilMapJob
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.results import WHEEL_FIELDS
from terrain_soil.core.vehicle import wheel_states_from_vehicle
from terrain_soil.demo.scenarios import get_scenario, run_scenario
from terrain_soil.report.log import log_from_output_messages
from terrain_soil.report.wheels_csv import CSV_COLUMNS
import yaml

REAL_BAG = (
    Path(__file__).resolve().parents[2] / 'shared' / 'data' / 'bags' / 'gazebo_skid4_joint_states'
)
SKID4_PARAMS = Path(__file__).resolve().parent / 'data' / 'skid4.yaml'
# Off the origin, so that a true odometry pose is never mistaken for an absent (all-zero) one.
START_POSE = (10.0, 5.0, 0.3)
SCENARIO = 'short_turn'
DURATION_S = 2.5


def _samples(params: TerrainParams) -> list:
    return list(
        run_scenario(
            get_scenario(SCENARIO),
            params,
            rate_hz=50.0,
            duration_s=DURATION_S,
            start_pose=START_POSE,
        )
    )


def _write(tmp: Path, name: str, params: TerrainParams, **kwargs) -> Path:
    return write_input_bag(tmp / name, _samples(params), params, **kwargs)


def _run(
    capsys: pytest.CaptureFixture[str], bag: Path, params_file: Path, out: Path, *extra: str
) -> tuple[int, str, str]:
    code = main([str(bag), '--params', str(params_file), '--out', str(out), *extra])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _refused(
    capsys: pytest.CaptureFixture[str], bag: Path, params_file: Path, out: Path, *extra: str
) -> str:
    code, _, err = _run(capsys, bag, params_file, out, *extra)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert 'Traceback' not in err
    return lines[0]


@pytest.fixture(scope='module')
def clean(
    tmp_path_factory: pytest.TempPathFactory, params: TerrainParams, params_file: Path
) -> dict:
    """Write the clean MCAP bag and evaluate it (with plots)."""
    tmp = tmp_path_factory.mktemp('clean')
    bag = _write(tmp, 'bag', params)
    result = evaluate_bag(bag, params, tmp / 'out')
    return {'bag': bag, 'out': tmp / 'out', 'summary': result.summary, 'result': result}


def _path_length_m(params: TerrainParams) -> float:
    s = _samples(params)
    xy = np.array([(p.x_m, p.y_m) for p in s])
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


# --- the clean bag ----------------------------------------------------------------------
def test_clean_bag_outputs(clean: dict, params: TerrainParams) -> None:
    out, summary = clean['out'], clean['summary']
    for name in (
        'wheels.csv',
        'summary.json',
        'sinkage.png',
        'power.png',
        'energy.png',
        'rut_map.png',
        'outputs/metadata.yaml',
        'outputs/outputs.mcap',
    ):
        assert (out / name).is_file(), name
    assert json.loads((out / 'summary.json').read_text()) == summary
    assert summary['stale_steps'] == 0
    assert summary['integrated_twist'] is False
    assert summary['input_rejections'] == {}
    assert_allclose(summary['distance_m'], _path_length_m(params), rtol=0.02)
    assert_allclose(summary['duration_s'], DURATION_S, atol=0.03)
    assert summary['energy_j'] > 0.0
    assert 0.0 < summary['max_sinkage_m'] < 0.2
    assert summary['min_slide_out_margin'] is not None
    mech = summary['energy_by_mechanism_j']
    assert_allclose(sum(mech.values()), summary['energy_j'], rtol=1e-6)
    wheels = summary['per_wheel']
    assert_allclose(sum(w['energy_j'] for w in wheels.values()), summary['energy_j'], rtol=1e-6)


def test_energy_matches_model_integral(clean: dict, params: TerrainParams) -> None:
    """The summary's integral of logged power equals the model's own energy_j."""
    log = clean['result'].log
    final_energy = log.arrays()['table'][-1, :, WHEEL_FIELDS.index('energy_j')]
    for name, e in zip(params.wheel_names, final_energy):
        assert_allclose(clean['summary']['per_wheel'][name]['energy_j'], e, rtol=1e-6)


def test_wheels_csv_layout(clean: dict, params: TerrainParams) -> None:
    with open(clean['out'] / 'wheels.csv', newline='') as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[:2] == ['time_s', 'wheel']
    assert header[2:12] == [
        'sinkage_m',
        'force_x_n',
        'force_y_n',
        'force_z_n',
        'power_w',
        'power_compaction_w',
        'power_longitudinal_bulldozing_w',
        'power_lateral_bulldozing_w',
        'power_shear_w',
        'energy_j',
    ]
    assert header[2:] == list(CSV_COLUMNS)
    assert len(rows) - 1 == clean['summary']['steps'] * len(params.wheel_names)
    assert [r[1] for r in rows[1:9]] == params.wheel_names


def test_output_bag_has_node_topics_and_layout(clean: dict, params: TerrainParams) -> None:
    messages = read_output_bag(clean['out'] / 'outputs')
    steps = clean['summary']['steps']
    assert len(messages['/terrain_soil/wheels/snapshot']) == steps
    assert len(messages['/terrain_soil/vehicle']) == steps
    for wheel in params.wheel_names:
        assert len(messages[f'/terrain_soil/wheels/{wheel}/wrench']) == steps
    layout = yaml.safe_load(messages['/terrain_soil/layout'][0][1].data)
    assert layout['wheel_snapshot']['fields'] == list(WHEEL_FIELDS)
    assert layout['wheel_snapshot']['wheels'] == params.wheel_names
    assert len(messages['/terrain_soil/soil_map']) >= 1
    # The snapshots decode back to exactly the rows of the CSV.
    log = log_from_output_messages(
        params.wheel_names,
        messages['/terrain_soil/wheels/snapshot'],
        messages['/terrain_soil/vehicle'],
    )
    assert_allclose(log.arrays()['table'], clean['result'].log.arrays()['table'], rtol=0, atol=0)
    meta = read_bag_metadata(clean['out'] / 'outputs')
    assert meta.storage == 'mcap'
    assert meta.message_count == sum(len(v) for v in messages.values())


def test_sqlite3_storage_gives_the_same_results(
    tmp_path: Path, clean: dict, params: TerrainParams, params_file: Path, capsys
) -> None:
    bag = _write(tmp_path, 'bag', params, storage='sqlite3')
    code, _, _ = _run(capsys, bag, params_file, tmp_path / 'out', '--no-plots')
    assert code == 0
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['storage'] == 'sqlite3'
    summary.pop('storage')
    expected = dict(clean['summary'])
    expected.pop('storage')
    assert summary == expected
    assert (tmp_path / 'out' / 'wheels.csv').read_bytes() == (
        clean['out'] / 'wheels.csv'
    ).read_bytes()


def test_determinism_identical_bytes(
    tmp_path: Path, clean: dict, params_file: Path, capsys
) -> None:
    for run in ('a', 'b'):
        assert _run(capsys, clean['bag'], params_file, tmp_path / run)[0] == 0
    files_a = sorted(
        p.relative_to(tmp_path / 'a') for p in (tmp_path / 'a').rglob('*') if p.is_file()
    )
    files_b = sorted(
        p.relative_to(tmp_path / 'b') for p in (tmp_path / 'b').rglob('*') if p.is_file()
    )
    assert files_a == files_b
    assert len(files_a) == 8
    for rel in files_a:
        assert (tmp_path / 'a' / rel).read_bytes() == (tmp_path / 'b' / rel).read_bytes(), rel


def test_speed_figures_printed_and_no_progress_bar_off_terminal(
    tmp_path: Path, clean: dict, params_file: Path, capsys
) -> None:
    code, out, err = _run(capsys, clean['bag'], params_file, tmp_path / 'out', '--no-plots')
    assert code == 0
    assert 'ms per step (reading + stepping + writing)' in out
    assert 'real-time factor' in out
    assert '\r' not in err and 'steps' not in err


def test_rate_flag(tmp_path: Path, clean: dict, params_file: Path, capsys) -> None:
    assert (
        _run(capsys, clean['bag'], params_file, tmp_path / 'out', '--no-plots', '--rate-hz', '50')[
            0
        ]
        == 0
    )
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['rate_hz'] == 50.0
    assert summary['steps'] == pytest.approx(clean['summary']['steps'] / 2, abs=1)
    assert_allclose(summary['energy_j'], clean['summary']['energy_j'], rtol=0.03)


@pytest.mark.parametrize('rate', ['1e9', '0.5', 'nan', '-3'])
def test_rate_outside_the_schema_range_is_refused(
    tmp_path: Path, clean: dict, params_file: Path, capsys, rate: str
) -> None:
    # 1e9 Hz used to step the bag for ever.
    line = _refused(capsys, clean['bag'], params_file, tmp_path / 'out', '--rate-hz', rate)
    assert 'must be between 1 and 2000 Hz (the range of update_rate_hz)' in line
    assert not (tmp_path / 'out').exists()


# --- the output writer ---------------------------------------------------------------------------
def _write_clean_outputs(writer, clean: dict, params: TerrainParams) -> None:
    """Write the clean run's steps (wrenches every other step, staggered) and a map."""
    arrays = clean['result'].log.arrays()
    n = len(params.wheel_names)
    writer.write_layout(0)
    for k, (model_t, table, vehicle) in enumerate(
        zip(arrays['model_time_s'], arrays['table'], arrays['vehicle'])
    ):
        writer.write_rows(
            1_000_000 * (k + 1), model_t, table, vehicle, wrench_wheels=wrench_wheels(k, n, 2)
        )
        if k == 10:
            model = TerrainModel(params)
            job = SoilMapJob(model, (0.0, 0.0), 3.0, 0.011, 'odom')
            writer.write_map(1_000_000 * (k + 1), job.advance(writer.types))
    writer.close()


def test_background_writer_writes_the_synchronous_bag(
    tmp_path: Path, clean: dict, params: TerrainParams
) -> None:
    _write_clean_outputs(OutputBagWriter(tmp_path / 'sync' / 'bag', params), clean, params)
    _write_clean_outputs(
        BackgroundBagWriter(tmp_path / 'child' / 'bag', params, batch_steps=7), clean, params
    )
    for name in ('bag.mcap', 'metadata.yaml'):
        assert (tmp_path / 'sync' / 'bag' / name).read_bytes() == (
            tmp_path / 'child' / 'bag' / name
        ).read_bytes(), name
    messages = read_output_bag(tmp_path / 'child' / 'bag')
    steps = len(clean['result'].log)
    # Every wheel's wrench on every other step.
    for wheel in params.wheel_names:
        assert len(messages[f'/terrain_soil/wheels/{wheel}/wrench']) == pytest.approx(
            steps / 2, abs=1
        )


def test_background_writer_failure_is_one_line(
    tmp_path: Path,
    clean: dict,
    params: TerrainParams,
    params_file: Path,
    capsys,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls = {'n': 0}
    write_rows = OutputBagWriter.write_rows

    def failing(self, *args, **kwargs):
        calls['n'] += 1
        if calls['n'] > 20:
            raise OSError(28, 'No space left on device')
        return write_rows(self, *args, **kwargs)

    # The writer's child process is forked from this one, so it inherits the patch.
    monkeypatch.setattr(OutputBagWriter, 'write_rows', failing)
    line = _refused(capsys, clean['bag'], params_file, tmp_path / 'out', '--no-plots')
    assert 'writing the output bag' in line and 'No space left on device' in line
    assert not (tmp_path / 'out' / 'summary.json').exists()


def test_wrenches_are_staggered_over_the_ticks() -> None:
    for every in (1, 2, 3, 5, 8, 10):
        ticks = [list(wrench_wheels(t, 8, every)) for t in range(3 * every)]
        for wheel in range(8):
            sent = [t for t, wheels in enumerate(ticks) if wheel in wheels]
            # Every wheel once in each run of ``every`` ticks, evenly spaced.
            assert np.all(np.diff(sent) == every) and len(sent) == 3
        assert max(len(w) for w in ticks) == -(-8 // every)


def test_soil_map_job_in_chunks_equals_one_read(params: TerrainParams) -> None:
    model = TerrainModel(params)
    samples = _samples(params)
    spin = np.zeros(len(params.wheel_names))
    for s in samples[:40]:
        model.step(
            0.02,
            wheel_states_from_vehicle(
                params,
                x_m=s.x_m,
                y_m=s.y_m,
                yaw_rad=s.yaw_rad,
                vx_m_s=s.vx_m_s,
                vy_m_s=0.0,
                yaw_rate_rad_s=s.yaw_rate_rad_s,
                spin_rad_s=spin,
            ),
        )
    types = message_types(jazzy_typestore())
    centre = (samples[39].x_m, samples[39].y_m)
    whole = SoilMapJob(model, centre, 4.0, 1.0, 'odom').advance(types)
    job = SoilMapJob(model, centre, 4.0, 1.0, 'odom')
    parts = [job.advance(types, 2) for _ in range(100) if not job.done]
    assert all(p is None for p in parts[:-1]) and len(parts) > 2
    assert whole.width > 0 and parts[-1].width == whole.width
    assert bytes(parts[-1].data) == bytes(whole.data)
    # A soil reset while the job runs abandons it.
    job = SoilMapJob(model, centre, 4.0, 1.0, 'odom')
    assert job.advance(types, 1) is None
    model.reset()
    assert job.advance(types) is None and job.done


# --- messy bags that are handled ----------------------------------------------------------------
def test_non_wheel_joints_are_ignored(
    tmp_path: Path, clean: dict, params: TerrainParams, params_file: Path, capsys
) -> None:
    extra = ['arm_1_link_joint', 'gripper_link_joint']
    bag = _write(tmp_path, 'bag', params, extra_joint_names=extra)
    code, _, err = _run(capsys, bag, params_file, tmp_path / 'out', '--no-plots')
    assert code == 0
    assert 'ignored non-wheel joints arm_1_link_joint, gripper_link_joint' in err
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['ignored_joints'] == extra
    assert summary['energy_j'] == clean['summary']['energy_j']


@pytest.mark.parametrize('odom_pose', ['zero', 'frozen'])
def test_zero_or_frozen_odometry_pose_integrates_twist(
    tmp_path: Path, clean: dict, params: TerrainParams, params_file: Path, capsys, odom_pose: str
) -> None:
    bag = _write(tmp_path, 'bag', params, odom_pose=odom_pose)
    code, _, err = _run(capsys, bag, params_file, tmp_path / 'out', '--no-plots')
    assert code == 0
    assert 'integrated the twist' in err
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['integrated_twist'] is True
    assert_allclose(summary['distance_m'], clean['summary']['distance_m'], rtol=0.02)
    assert_allclose(summary['energy_j'], clean['summary']['energy_j'], rtol=0.02)


def test_utm_pose_topic(
    tmp_path: Path, clean: dict, params: TerrainParams, params_file: Path, capsys
) -> None:
    bag = _write(
        tmp_path,
        'bag',
        params,
        odom_pose='zero',
        pose_topic='/gnss/pose',
        pose_origin_xy_m=(412_345.0, 3_012_345.0),
    )
    code, _, err = _run(capsys, bag, params_file, tmp_path / 'out', '--pose-topic', '/gnss/pose')
    assert code == 0, err
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['topics']['pose'] == '/gnss/pose'
    assert summary['integrated_twist'] is False
    assert_allclose(summary['distance_m'], clean['summary']['distance_m'], rtol=0.02)
    assert_allclose(summary['energy_j'], clean['summary']['energy_j'], rtol=0.02)
    # Without the flag the tool says the pose topic is there and integrates the zero-pose twist.
    code, _, err = _run(capsys, bag, params_file, tmp_path / 'out2', '--no-plots')
    assert code == 0
    assert 'pass --pose-topic to use it' in err


def test_input_rejections_are_counted(
    tmp_path: Path, clean: dict, params: TerrainParams, params_file: Path, capsys
) -> None:
    samples = _samples(params)
    repeated = samples[:50] + [samples[49]] + samples[50:]
    bag = write_input_bag(tmp_path / 'bag', repeated, params)
    code, _, err = _run(capsys, bag, params_file, tmp_path / 'out', '--no-plots')
    assert code == 0
    assert 'input rejections: duplicate_stamp 2' in err
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['input_rejections'] == {'duplicate_stamp': 2}
    assert summary['energy_j'] == clean['summary']['energy_j']


def test_bag_without_type_definitions_uses_jazzy_ones(
    tmp_path: Path, clean: dict, params: TerrainParams, params_file: Path, capsys
) -> None:
    """A bag whose metadata carries no message definitions (pre-Iron rosbag2) is handled."""
    bag = _write(tmp_path, 'bag', params, storage='sqlite3')
    with sqlite3.connect(bag / 'bag.db3') as db:
        db.execute('DELETE FROM message_definitions')
    code, _, _ = _run(capsys, bag, params_file, tmp_path / 'out', '--no-plots')
    assert code == 0
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['energy_j'] == clean['summary']['energy_j']


def test_joint_topic_found_by_type(
    tmp_path: Path, clean: dict, params: TerrainParams, params_file: Path, capsys
) -> None:
    bag = _write(tmp_path, 'bag', params, joint_topic='/robot/joint_states')
    code, _, err = _run(capsys, bag, params_file, tmp_path / 'out', '--no-plots')
    assert code == 0
    assert 'using /robot/joint_states' in err


# --- messy bags that are refused --------------------------------------------------------------
def test_no_odometry_is_refused_naming_the_topics(
    tmp_path: Path, params: TerrainParams, params_file: Path, capsys
) -> None:
    bag = _write(tmp_path, 'bag', params, odom_topic=None)
    line = _refused(capsys, bag, params_file, tmp_path / 'out')
    assert 'no nav_msgs/msg/Odometry topic' in line
    assert '/joint_states (sensor_msgs/msg/JointState' in line
    assert '--odom-topic' in line


def test_missing_type_in_metadata_is_refused(
    tmp_path: Path, params: TerrainParams, params_file: Path, capsys
) -> None:
    bag = _write(tmp_path, 'bag', params)
    meta_path = bag / 'metadata.yaml'
    meta = yaml.safe_load(meta_path.read_text())
    for entry in meta['rosbag2_bagfile_information']['topics_with_message_count']:
        entry['topic_metadata'].pop('type')
    meta_path.write_text(yaml.safe_dump(meta))
    line = _refused(capsys, bag, params_file, tmp_path / 'out')
    assert 'gives no message type for /joint_states, /odom' in line
    assert '/joint_states (type missing)' in line and 'ros2 bag reindex' in line


def test_joint_names_unlike_the_parameters_are_refused(
    tmp_path: Path, params: TerrainParams, params_file: Path, capsys
) -> None:
    renamed = params.replace({'vehicle.spin_joint_names': [f'axle_{k}' for k in range(8)]})
    bag = _write(tmp_path, 'bag', renamed)
    line = _refused(capsys, bag, params_file, tmp_path / 'out')
    assert "none of the parameters' wheel joints" in line
    assert 'its joints are axle_0, axle_1' in line and 'vehicle.spin_joint_names' in line


def test_progress_bar_on_a_terminal() -> None:
    master, slave = pty.openpty()
    with os.fdopen(slave, 'w') as terminal:
        bar = _Progress(20, terminal)
        for k in range(1, 21):
            bar.update(k)
        bar.close()
        drawn = ''
        while select.select([master], [], [], 0.2)[0]:
            drawn += os.read(master, 4096).decode()
    os.close(master)
    assert '100.0% 20/20 steps' in drawn
    assert drawn.count(' steps') == 20


def test_empty_bag_is_refused(
    tmp_path: Path, params: TerrainParams, params_file: Path, capsys
) -> None:
    store = jazzy_typestore()
    with Writer(tmp_path / 'empty', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState', typestore=store)
        writer.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=store)
    line = _refused(capsys, tmp_path / 'empty', params_file, tmp_path / 'out')
    assert 'empty bag' in line and '/odom (nav_msgs/msg/Odometry, 0 msgs)' in line


@pytest.mark.parametrize('storage,suffix', [('mcap', 'mcap'), ('sqlite3', 'db3')])
def test_truncated_bag_is_refused(
    tmp_path: Path, params: TerrainParams, params_file: Path, capsys, storage: str, suffix: str
) -> None:
    bag = _write(tmp_path, 'bag', params, storage=storage)
    data_file = bag / f'bag.{suffix}'
    data = data_file.read_bytes()
    data_file.write_bytes(data[: len(data) // 2])
    line = _refused(capsys, bag, params_file, tmp_path / 'out')
    assert line.startswith(f'terrain-soil-eval: error: {bag} ')
    assert 'truncated or corrupt' in line
    # What the bag should hold, from its metadata.yaml or its readable part.
    assert '/joint_states (sensor_msgs/msg/JointState' in line
    assert '/odom (nav_msgs/msg/Odometry' in line
    assert not (tmp_path / 'out').exists()


def test_not_a_bag_is_refused(tmp_path: Path, params_file: Path, capsys) -> None:
    (tmp_path / 'folder').mkdir()
    (tmp_path / 'folder' / 'notes.txt').write_text('hello')
    assert 'not a rosbag2 folder' in _refused(
        capsys, tmp_path / 'folder', params_file, tmp_path / 'o1'
    )
    assert 'is a file' in _refused(
        capsys, tmp_path / 'folder' / 'notes.txt', params_file, tmp_path / 'o2'
    )
    assert 'does not exist' in _refused(capsys, tmp_path / 'missing', params_file, tmp_path / 'o3')


def test_console_script_refuses_with_exit_2_and_one_line(
    tmp_path: Path, params_file: Path
) -> None:
    exe = Path(sys.executable).parent / 'terrain-soil-eval'
    proc = subprocess.run(
        [str(exe), str(tmp_path), '--params', str(params_file), '--out', str(tmp_path / 'out')],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f'terrain-soil-eval: error: {tmp_path} is not a rosbag2 folder: no metadata.yaml and no '
        '.mcap or .db3 files'
    ]


# --- the real recording ----------------------------------------------------------------------
@pytest.mark.skipif(
    not REAL_BAG.is_dir(), reason='shared/data/bags/gazebo_skid4_joint_states missing'
)
def test_real_recording_without_odometry_is_refused(tmp_path: Path, capsys) -> None:
    line = _refused(capsys, REAL_BAG, SKID4_PARAMS, tmp_path / 'out')
    assert 'no nav_msgs/msg/Odometry topic' in line
    assert '/joint_states (sensor_msgs/msg/JointState, 1866 msgs)' in line
    assert '/imu/data (sensor_msgs/msg/Imu, 4712 msgs)' in line
    assert '--odom-topic' in line
    assert not (tmp_path / 'out').exists()


@pytest.mark.skipif(
    not REAL_BAG.is_dir(), reason='shared/data/bags/gazebo_skid4_joint_states missing'
)
def test_real_recording_joint_states_are_read(tmp_path: Path) -> None:
    """Its JointState stream decodes; wheel joints are found among the arm joints."""
    params = TerrainParams.from_yaml(SKID4_PARAMS)
    from terrain_soil.bridge.inputs import InputStatus, InputTracker

    tracker = InputTracker(params)
    topics = bag_topics(REAL_BAG)
    assert topics['/joint_states'] == ('sensor_msgs/msg/JointState', 1866)
    decoded = 0
    store = jazzy_typestore()
    for _, msgtype, _, raw in iter_messages(REAL_BAG, ['/joint_states']):
        msg = store.deserialize_cdr(raw, msgtype)
        assert tracker.add_joint_state(msg, decoded * 0.05 + 1.0) is InputStatus.OK
        decoded += 1
    assert decoded == 1866
    assert tracker.missing_wheels() == []
    assert 'arm_1_link_joint' in tracker.ignored_joints
