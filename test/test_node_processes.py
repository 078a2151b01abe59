"""
The terrain_soil node across process boundaries.

The node runs as its own process, started by its console script
(``terrain_soil_node --ros-args --params-file config/stryker_cl.yaml``) as a
user of the pip install would; the Stryker's inputs come from another process
(``scripted_stryker.py``) or from this test process; the outputs, parameters
and services are used from this test process. All of it on loopback, in this
test process's ROS domain (see conftest).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
import math
import os
from pathlib import Path
import signal
import sys
import time
from typing import Any

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_test_utils import (
    call_service,
    fresh_context,
    node_command,
    NODE_EXECUTABLE,
    OutputCollector,
    Outputs,
    RosProcess,
    SCRIPTED_STRYKER,
    spin_for,
    spin_until,
    start_process,
    trigger,
    Vehicle,
)
from scripted_stryker import CircleDrive, joint_state_msg, odometry_msg, reference_run
from std_srvs.srv import Trigger
from terrain_soil.bridge.inputs import CONFIRM_MESSAGES
from terrain_soil.core.params import default_values, TerrainParams

# The model step costs about a third at 0.1 m of what it costs at 5 cm and its results
# differ by < 1 %; the comparison below runs the model at the same resolution. Wrenches at
# 20 Hz keep this Python test process, which receives everything, from falling behind.
NODE_ARGS = node_command('grid.resolution_m:=0.1', 'wrench_rate_hz:=20.0')
DRIVE_S = 4.0
DEFAULTS = default_values()


@dataclass
class Remote:
    """The node process and this process's view of it."""

    process: RosProcess
    tester: Node
    executor: SingleThreadedExecutor
    out: Outputs

    def trigger(self, service: str) -> Trigger.Response:
        """Call one of the node's Trigger services."""
        return trigger(self.executor, self.tester, service)

    def set_parameters(self, **values: Any) -> list[Any]:
        """Set parameters through the node's set_parameters service (dots in names as '__')."""
        client = self.tester.create_client(SetParameters, '/terrain_soil/set_parameters')
        request = SetParameters.Request(
            parameters=[
                Parameter(k.replace('__', '.'), value=v).to_parameter_msg()
                for k, v in values.items()
            ]
        )
        try:
            return call_service(self.executor, client, request).results
        finally:
            self.tester.destroy_client(client)

    def get_parameter(self, name: str) -> Any:
        """One parameter value through /terrain_soil/get_parameters."""
        client = self.tester.create_client(GetParameters, '/terrain_soil/get_parameters')
        try:
            (value,) = call_service(
                self.executor, client, GetParameters.Request(names=[name])
            ).values
        finally:
            self.tester.destroy_client(client)
        return Parameter.from_parameter_msg(ParameterMsg(name=name, value=value)).value

    def wait_snapshots(self, n: int, timeout_s: float = 10.0) -> None:
        """Spin until ``n`` more snapshots arrived."""
        target = len(self.out.snapshots) + n
        spin_until(
            self.executor, lambda: len(self.out.snapshots) >= target, timeout_s, f'{n} snapshots'
        )

    def wait_diagnostics(self, predicate: Any = None, timeout_s: float = 6.0) -> None:
        """Spin until a new diagnostics message arrives (for which ``predicate(out)`` holds)."""
        count = len(self.out.diagnostics)
        spin_until(
            self.executor,
            lambda: (
                len(self.out.diagnostics) > count and (predicate is None or predicate(self.out))
            ),
            timeout_s,
            'diagnostics',
        )

    def assert_alive(self) -> None:
        """Assert that the node process still runs."""
        assert self.process.alive, f'node exited: {self.process.output()[1][-2000:]}'


@pytest.fixture(scope='module')
def remote() -> Iterator[Remote]:
    """Start the node as a separate process and a test node in this process."""
    process = start_process(NODE_ARGS, os.environ)
    context = fresh_context()
    tester = rclpy.create_node('process_tester', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(tester)
    collector = OutputCollector(tester, TerrainParams.from_mapping().wheel_names)
    try:
        spin_until(
            executor,
            lambda: bool(collector.out.layout) and len(collector.out.snapshots) > 5,
            30.0,
            'the node process to publish',
        )
        yield Remote(process, tester, executor, collector.out)
    finally:
        executor.shutdown()
        tester.destroy_node()
        rclpy.try_shutdown(context=context)
        _, stderr = process.stop()
        assert 'Traceback' not in stderr, stderr


def _drive_in_another_process(duration_s: float) -> RosProcess:
    """Start the scripted Stryker on its 30 m circle, as a process of its own."""
    return start_process(
        [
            sys.executable,
            str(SCRIPTED_STRYKER),
            '--duration-s',
            str(duration_s),
            '--rate-hz',
            '100',
        ],
        os.environ,
    )


def _finish(remote: Remote, script: RosProcess, timeout_s: float) -> None:
    """Spin while the scripted vehicle runs; it must exit 0."""
    spin_until(remote.executor, lambda: not script.alive, timeout_s, 'the scripted Stryker')
    stdout, stderr = script.stop()
    assert script.popen.returncode == 0, stderr
    assert 'done' in stdout


def _valid(remote: Remote) -> list[Any]:
    # zero_result (stale inputs) has zero normal force; stepped results carry the wheel load.
    return [s for s in remote.out.snapshots if np.all(s.field('force_z_n') > 0.0)]


# --- start-up ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ('text', 'name'),
    [
        ('soil:\n      friction_angle_deg: 95.0', 'soil.friction_angle_deg'),
        ('soil:\n      cohesion_kpa: soft', 'soil.cohesion_kpa'),
        ('update_rate_hz: 100.0\n    wrench_rate_hz: 400.0', 'wrench_rate_hz'),
    ],
)
def test_invalid_params_file_exits_2_with_one_line(tmp_path: Path, text: str, name: str) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(f'terrain_soil:\n  ros__parameters:\n    {text}\n')
    proc = start_process(
        node_command(params_file=path), os.environ
    )
    assert proc.wait(30.0) == 2
    stdout, stderr = proc.stop()
    lines = [line for line in (stdout + stderr).splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert 'Traceback' not in stderr
    assert name in lines[0] and 'FATAL' in lines[0]


@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_help_prints_the_usage_and_exits_0(flag: str) -> None:
    proc = start_process([str(NODE_EXECUTABLE), flag], os.environ)
    assert proc.wait(20.0) == 0
    stdout, stderr = proc.stop()
    assert '--params-file' in stdout and 'python -m terrain_soil.core.params --markdown' in stdout
    assert 'Traceback' not in stderr and 'wheels at' not in stdout + stderr


def test_repeated_interrupts_while_driving_exit_cleanly() -> None:
    # ros2 launch forwards a second SIGINT while the node is shutting down.
    for _ in range(3):
        proc = start_process(NODE_ARGS, os.environ)
        script = _drive_in_another_process(20.0)
        try:
            deadline = time.monotonic() + 30.0
            while 'wheels at' not in ''.join(proc.output()) and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(1.5)
            assert proc.alive, proc.output()[1][-2000:]
            proc.popen.send_signal(signal.SIGINT)
            time.sleep(0.05)
            proc.popen.send_signal(signal.SIGINT)
            code = proc.wait(20.0)
        finally:
            _, stderr = proc.stop()
            script.stop()
        assert code == 0, stderr[-2000:]
        assert 'Traceback' not in stderr, stderr[-2000:]


# --- the circle drive against the model ----------------------------------------------------------
def test_circle_drive_matches_the_model_run_directly(remote: Remote) -> None:
    assert remote.trigger('reset_soil').success
    spin_for(remote.executor, 0.2)
    remote.out.clear()
    script = _drive_in_another_process(DRIVE_S)
    _finish(remote, script, DRIVE_S + 30.0)
    spin_for(remote.executor, 0.2)
    remote.assert_alive()
    valid = _valid(remote)
    end_s = valid[-1].time_s
    last = [s for s in valid if s.time_s > end_s - 1.0]
    assert end_s > 3.0 and len(last) > 20
    node_sinkage_m = np.mean([s.field('sinkage_m') for s in last], axis=0)
    node_power_w = np.mean([s.field('power_w').sum() for s in last])

    params = TerrainParams.from_mapping({'grid.resolution_m': 0.1})
    reference = reference_run(params, CircleDrive(), DRIVE_S)
    ref_last = [r for r in reference if r.time_s > DRIVE_S - 1.0]
    ref_sinkage_m = np.mean([r.sinkage_m for r in ref_last], axis=0)
    ref_power_w = np.mean([r.total_power_w for r in ref_last])
    # The node steps at its own ticks (jittered 10 ms, inputs extrapolated to each tick) and
    # its last second starts wherever its first input arrived; after 2 s the drive is in a
    # steady state, where jittered steps and a 1 s shift change the model's results < 1 %.
    np.testing.assert_allclose(node_sinkage_m, ref_sinkage_m, rtol=0.03)
    assert node_power_w == pytest.approx(ref_power_w, rel=0.03)
    assert all(np.all(np.isfinite(s.table)) for s in remote.out.snapshots)
    for wheel, msgs in remote.out.wrenches.items():
        assert msgs and {m.header.frame_id for m in msgs} == {wheel}


# --- parameters from another process -------------------------------------------------------------
def test_parameters_set_from_another_process(remote: Remote) -> None:
    # Fresh soil: the drive starts where the previous one did, and its old ruts would
    # change the forces between the windows compared below.
    assert remote.trigger('reset_soil').success
    remote.out.clear()
    script = _drive_in_another_process(9.0)
    try:
        spin_until(remote.executor, lambda: bool(_valid(remote)), 20.0, 'outputs of the drive')
        spin_for(remote.executor, 1.5)

        def mean_force_x(duration_s: float = 0.5) -> np.ndarray:
            remote.out.clear()
            spin_for(remote.executor, duration_s)
            return np.mean([s.field('force_x_n') for s in _valid(remote)], axis=0)

        baseline = mean_force_x()
        (accepted,) = remote.set_parameters(soil__cohesion_kpa=5.0)
        assert accepted.successful, accepted.reason
        assert remote.get_parameter('soil.cohesion_kpa') == 5.0
        spin_for(remote.executor, 0.3)
        softer = mean_force_x()
        # Less cohesion: less thrust (Eq. 4) at the same slip, less bulldozing resistance.
        assert np.max(np.abs(softer - baseline) / np.abs(baseline)) > 0.05

        (rejected,) = remote.set_parameters(soil__friction_angle_deg=95.0)
        assert not rejected.successful
        assert 'soil.friction_angle_deg' in rejected.reason
        assert (
            remote.get_parameter('soil.friction_angle_deg') == DEFAULTS['soil.friction_angle_deg']
        )
        unchanged = mean_force_x()
        # Later windows of the drive differ by a few % per wheel as the rear axles meet the
        # ruts of the front ones; the vehicle total says whether anything changed.
        assert unchanged.sum() == pytest.approx(softer.sum(), rel=0.03)
        np.testing.assert_allclose(unchanged, softer, rtol=0.06)

        for values, why in (
            ({'update_rate_hz': 5000.0}, 'update_rate_hz'),
            ({'wrench_rate_hz': 500.0}, 'exceeds update_rate_hz'),
            ({'grid__resolution_m': 0.05}, 'read-only'),
        ):
            (result,) = remote.set_parameters(**values)
            assert not result.successful and why in result.reason
        assert remote.get_parameter('update_rate_hz') == 100.0

        # As `ros2 param set /terrain_soil update_rate_hz 80` sends it: an integer.
        (result,) = remote.set_parameters(update_rate_hz=80)
        assert result.successful, result.reason
        assert remote.get_parameter('update_rate_hz') == 80.0
        assert isinstance(remote.get_parameter('update_rate_hz'), float)
        (result,) = remote.set_parameters(update_rate_hz=True)
        assert not result.successful and 'Wrong parameter type' in result.reason
        (result,) = remote.set_parameters(update_rate_hz=100)
        assert result.successful, result.reason

        # The service sets one parameter after the other: lower the wrench rate first.
        results = remote.set_parameters(wrench_rate_hz=50.0, update_rate_hz=50.0)
        assert all(r.successful for r in results), [r.reason for r in results]
        spin_for(remote.executor, 0.3)
        remote.out.clear()
        spin_for(remote.executor, 1.0)
        steps = np.diff([s.time_s for s in _valid(remote)])
        # The model time advances by the new timer period at every tick.
        assert float(np.median(steps)) == pytest.approx(0.02, rel=0.25)
    finally:
        remote.set_parameters(
            soil__cohesion_kpa=DEFAULTS['soil.cohesion_kpa'],
            update_rate_hz=100.0,
            wrench_rate_hz=20.0,
        )
        _finish(remote, script, 30.0)
    remote.assert_alive()


# --- bad inputs from another process -------------------------------------------------------------
def test_bad_inputs_from_another_process(remote: Remote) -> None:
    params = TerrainParams.from_mapping()
    vehicle = Vehicle(remote.tester, params)
    vehicle.drive_for(remote.executor, 0.5)
    now = vehicle.last_stamp_s
    bad = {
        'non_finite': [
            joint_state_msg(params, [math.nan] * 8, now + 0.001),
            odometry_msg((10.0, 5.0, 0.2), (math.inf, 0.0, 0.0), now + 0.001),
        ],
        'duplicate_stamp': [joint_state_msg(params, vehicle.drive.spin_rad_s(params), now)],
        'out_of_order': [joint_state_msg(params, vehicle.drive.spin_rad_s(params), now - 0.05)],
        'absurd_speed': [odometry_msg((10.0, 5.0, 0.2), (250.0, 0.0, 0.0), now + 0.002)],
        'no_wheel_joints': [_unknown_wheels(params, now + 0.003)],
    }
    for kind, msgs in bad.items():
        for msg in msgs:
            (vehicle.joints if hasattr(msg, 'velocity') else vehicle.odom).publish(msg)
    vehicle.drive_for(remote.executor, 0.3)

    def counted(out: Outputs) -> bool:
        entry = out.diagnostic('inputs')
        return entry is not None and all(int(entry[2].get(f'rejected.{k}', 0)) >= 1 for k in bad)

    remote.wait_diagnostics(counted, timeout_s=6.0)
    _, _, values = remote.out.diagnostic('inputs')
    assert 'turret_joint' in values['ignored_joints']

    # A simulator reset: every stamp 30 s back, on enough consecutive messages to be believed.
    resets_before = int(values['input_clock_resets_total'])
    restart_s = vehicle.last_stamp_s - 30.0
    for k in range(CONFIRM_MESSAGES):
        vehicle.publish(restart_s + 0.01 * k)
        spin_for(remote.executor, 0.01)
    remote.wait_diagnostics(
        lambda out: int(out.diagnostic('inputs')[2]['input_clock_resets_total']) > resets_before
    )
    vehicle.drive_for(remote.executor, 0.3)
    remote.assert_alive()
    assert all(np.all(np.isfinite(s.table)) for s in remote.out.snapshots)
    assert all(np.all(np.isfinite(t)) for t in remote.out.totals)


def _unknown_wheels(params: TerrainParams, stamp_s: float) -> Any:
    msg = joint_state_msg(params, [], stamp_s, extra_joints=['turret_joint'])
    msg.name, msg.velocity, msg.position = ['turret_joint'], [0.0], [0.0]
    return msg


# --- services from another process ---------------------------------------------------------------
def test_soil_services_from_another_process(remote: Remote, tmp_path: Path) -> None:
    state = tmp_path / 'soil.npz'
    results = remote.set_parameters(soil_state_file=str(state), map_rate_hz=5.0)
    assert all(r.successful for r in results)
    vehicle = Vehicle(remote.tester, TerrainParams.from_mapping())
    vehicle.drive_for(remote.executor, 1.0)
    spin_for(remote.executor, 0.8)

    def next_map() -> Any:
        # The second map after a call: the first may have left before the call was served.
        count = len(remote.out.maps)
        spin_until(remote.executor, lambda: len(remote.out.maps) > count + 1, 5.0, 'a soil map')
        return remote.out.maps[-1]

    response = remote.trigger('save_soil')
    assert response.success, response.message
    assert state.is_file()
    saved = next_map()
    assert saved.width > 0
    assert remote.trigger('reset_soil').success
    assert next_map().width == 0
    response = remote.trigger('load_soil')
    assert response.success, response.message
    restored = next_map()
    assert restored.width == saved.width and bytes(restored.data) == bytes(saved.data)

    (result,) = remote.set_parameters(soil_state_file=str(tmp_path / 'missing.npz'))
    assert result.successful
    response = remote.trigger('load_soil')
    assert not response.success and 'missing.npz' in response.message
    assert bytes(next_map().data) == bytes(saved.data)
    remote.set_parameters(map_rate_hz=1.0)
    remote.assert_alive()
