"""
The terrain_soil node under faults: it stays up, stays responsive and says what limits it.

In-process tests, most with the node spun as ``terrain_soil_node`` spins it
(:func:`terrain_soil.ros.node.spin` on its :class:`~terrain_soil.ros.executor.LoopExecutor`,
in a thread of this process) beside a test node on an executor of its own; one
process test sends the node a ``/clock`` that rclpy cannot take.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import os
import threading
import time
from types import SimpleNamespace
from typing import Any

from builtin_interfaces.msg import Time
import node_harness
from node_harness import Harness, running
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_test_utils import (
    call_service,
    fresh_context,
    node_command,
    OutputCollector,
    spin_for,
    spin_until,
    start_process,
    trigger,
)
from rosgraph_msgs.msg import Clock
from terrain_soil.bridge.lanes import TickStatus
from terrain_soil.core.params import TerrainParams
from terrain_soil.ros import diagnostics as diagnostics_module
from terrain_soil.ros import node as node_module
from terrain_soil.ros.diagnostics import clock_note, LoopStats, time_base_note

# Bounds of the waits for something that happens while a step or a write is held [s].
HELD_S = 20.0


@contextmanager
def spinning(overrides: dict[str, Any] | None = None) -> Iterator[Harness]:
    """Run the node on its own executor in a thread, as main() does, and a test node here."""
    with node_harness.spinning(overrides, tester_name='fault_tester') as h:
        yield h


def _get_parameter(h: Harness, name: str) -> Any:
    client = h.tester.create_client(GetParameters, '/terrain_soil/get_parameters')
    try:
        (value,) = call_service(h.executor, client, GetParameters.Request(names=[name])).values
    finally:
        h.tester.destroy_client(client)
    return value.double_value


def _set_parameter(h: Harness, name: str, value: Any) -> Any:
    client = h.tester.create_client(SetParameters, '/terrain_soil/set_parameters')
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    try:
        (result,) = call_service(h.executor, client, request).results
    finally:
        h.tester.destroy_client(client)
    return result


def _diagnostics_after(h: Harness, count: int, timeout_s: float = 6.0) -> None:
    spin_until(h.executor, lambda: len(h.out.diagnostics) > count, timeout_s, 'diagnostics')


# --- nothing ends the process ------------------------------------------------------------
def test_an_exception_in_an_input_callback_is_counted_and_survived(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    with running() as h:
        h.vehicle.drive_for(h.executor, 0.3)

        def broken(msg: Any, stamp_s: float, now_ns: int | None = None) -> None:
            raise IndexError('index 9223372036854775807 is out of bounds')

        monkeypatch.setattr(h.node.core, 'take_joint_state', broken)
        h.vehicle.drive_for(h.executor, 0.3)
        assert h.node.loop_stats.callback_errors > 0
        count = len(h.out.diagnostics)
        h.wait_ticks(3)
        _diagnostics_after(h, count)
        level, message, values = h.out.diagnostic('loop')
        assert level == 1 and 'IndexError' in message and '/joint_states' in message
        assert int(values['callback_errors_total']) > 0


def test_a_negative_clock_does_not_end_the_node_process() -> None:
    proc = start_process(
        node_command('grid.resolution_m:=0.1', 'use_sim_time:=true'), os.environ
    )
    context = fresh_context()
    tester = rclpy.create_node('clock_tester', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(tester)
    collector = OutputCollector(tester, TerrainParams.from_mapping().wheel_names)
    clock = tester.create_publisher(Clock, '/clock', 10)
    try:
        spin_until(executor, lambda: clock.get_subscription_count() > 0, 30.0, 'the node')
        spin_until(executor, lambda: bool(collector.out.layout), 30.0, 'the layout')

        def publish_clock(sec: int, nanosec: int = 0) -> None:
            clock.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))
            spin_for(executor, 0.02)

        for k in range(20):
            publish_clock(10, k * 10**7)
        # rclpy's /clock callback raises ValueError on this (seconds must not be negative).
        for _ in range(3):
            publish_clock(-5)
        assert proc.alive, proc.output()[1][-2000:]
        count = len(collector.out.snapshots)
        for k in range(30):
            publish_clock(11, k * 10**7)
        spin_until(
            executor,
            lambda: len(collector.out.snapshots) > count + 5,
            10.0,
            'ticks after the negative /clock',
        )
        assert trigger(executor, tester, 'reset_soil').success
        spin_until(
            executor,
            lambda: (d := collector.out.diagnostic('loop')) is not None
            and int(d[2]['callback_errors_total']) > 0,
            6.0,
            'the callback error in the diagnostics',
        )
        assert proc.alive
    finally:
        executor.shutdown()
        tester.destroy_node()
        rclpy.try_shutdown(context=context)
        _, stderr = proc.stop()
    assert 'Traceback' not in stderr, stderr[-2000:]
    failed = [line for line in stderr.splitlines() if 'callback failed' in line]
    # One line for three bad messages: throttled.
    assert len(failed) == 1 and 'ValueError' in failed[0] and 'clock_callback' in failed[0]


# --- diagnostics on wall time, and what limits the rate -------------------------------------
def test_diagnostics_go_on_and_say_when_the_clock_stops() -> None:
    with running({'use_sim_time': True}) as h:
        spin_until(h.executor, h.vehicle.matched, 10.0, 'input subscriptions')
        for k in range(10):
            h.vehicle.publish_clock(42 * 10**9 + k * 10**7)
            spin_for(h.executor, 0.01)
        count = len(h.out.diagnostics)
        # No /clock from here on: the node clock stands at 42.09 s.
        _diagnostics_after(h, count + 2, timeout_s=6.0)
        level, message, values = h.out.diagnostic('loop')
        assert level == 1
        assert message.startswith('/clock stopped (sim time frozen at 42.090 s for ')
        assert values['clock'] == message


def test_a_coarse_clock_is_named_as_the_rate_limit() -> None:
    with running({'use_sim_time': True, 'update_rate_hz': 500.0}) as h:
        spin_until(h.executor, h.vehicle.matched, 10.0, 'input subscriptions')
        start_ns = 100 * 10**9

        def clock_says_so() -> bool:
            entry = h.out.diagnostic('loop')
            return entry is not None and 'the /clock (sim time) advances' in entry[1]

        deadline = time.monotonic() + 10.0
        k = 0
        while not clock_says_so() and time.monotonic() < deadline:
            h.vehicle.publish_clock(start_ns + k * 10**7)
            k += 1
            spin_for(h.executor, 0.01)
        assert clock_says_so(), h.out.diagnostic('loop')
        level, message, _ = h.out.diagnostic('loop')
        assert level == 1
        assert message.startswith('ticking at ~100 Hz of 500 Hz: the /clock (sim time) advances')
        assert 'in 10 ms steps' in message


def test_clock_note() -> None:
    assert clock_note(False, 12.0, 30.0) == ''
    assert clock_note(True, 12.0, 0.5) == ''
    assert clock_note(True, 12.3, 3.0) == (
        '/clock stopped (sim time frozen at 12.300 s for 3.0 s wall)'
    )
    assert 'no /clock' in clock_note(True, 0.0, 3.0)


def test_loop_stats_count_callback_errors_per_window() -> None:
    stats = LoopStats(0.01)
    stats.record_callback_error('/odom: IndexError: out of bounds')
    window = stats.take_window(1.0)
    assert window['callback_errors'] == 1 and stats.callback_errors == 1
    assert stats.take_window(2.0)['callback_errors'] == 0
    assert stats.last_callback_error == '/odom: IndexError: out of bounds'


def test_loop_stats_give_the_period_error_of_each_window() -> None:
    stats = LoopStats(0.001)
    time_s = 0.0
    # 100 ticks 1 ms apart, but one 1.6 ms and one 3 ms after the one before.
    for dt_s in [0.001] * 49 + [0.0016] + [0.001] * 49 + [0.003]:
        time_s += dt_s
        tick = SimpleNamespace(status=TickStatus.STALE, time_s=time_s, dt_s=dt_s, error=None)
        stats.record(tick, 1e-4, None)
    window = stats.take_window(time_s)
    errors_s = np.array([0.0] * 98 + [0.0006, 0.002])
    assert window['period_error_p99_s'] == pytest.approx(np.percentile(errors_s, 99))
    assert 0.0006 < window['period_error_p99_s'] < 0.002
    # A new window starts empty.
    assert stats.take_window(time_s + 1.0)['period_error_p99_s'] == 0.0


def test_loop_stats_keep_a_bounded_number_of_tick_intervals(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(diagnostics_module, '_MAX_WINDOW_INTERVALS', 10)
    stats = LoopStats(0.001)
    # A window that nobody takes: the first 10 intervals are kept, no more.
    for k in range(50):
        dt_s = 0.001 if k < 10 else 0.5
        stats.record(SimpleNamespace(status=TickStatus.STALE, time_s=k * 1e-3, dt_s=dt_s,
                                     error=None), 1e-4, None)
    window = stats.take_window(1.0)
    assert window['ticks'] == 50
    assert window['period_error_p99_s'] == pytest.approx(0.0, abs=1e-12)


# --- sim time against wall time ---------------------------------------------------------------
@pytest.mark.parametrize(
    ('stamp_s', 'clock_s', 'sim_time', 'kind', 'text'),
    [
        (12.3, 1.8e9, False, 'sim_stamps', 'start it with -p use_sim_time:=true'),
        (1.8e9, 12.3, True, 'wall_stamps', 'set use_sim_time:=false (or publish /clock)'),
        (12.3, 0.0, True, 'no_clock', 'publish /clock'),
        (0.0, 1.8e9, False, 'unstamped', 'no stamp'),
        (1.8e9 - 30.0, 1.8e9, False, 'offset', 'input stamps are -30.000 s from the node'),
    ],
)
def test_time_base_note_says_what_to_set(
    stamp_s: float, clock_s: float, sim_time: bool, kind: str, text: str
) -> None:
    found = time_base_note(stamp_s, clock_s, sim_time=sim_time, tolerance_s=0.5)
    assert found is not None
    assert found[0] == kind and text in found[1]
    assert time_base_note(clock_s + 0.1, clock_s, sim_time=sim_time, tolerance_s=0.5) is None


def test_sim_stamps_on_a_wall_clock_node_are_named_once(
    capfd: pytest.CaptureFixture[str],
) -> None:
    with running() as h:
        h.vehicle.drive_for(h.executor, 0.1)
        count = len(h.out.diagnostics)
        # As the demo vehicle stamps them: sim time since its start.
        for k in range(30):
            h.vehicle.publish(12.3 + 0.01 * k)
            spin_for(h.executor, 0.01)
        _diagnostics_after(h, count)
        assert 'inputs are stamped in sim time (t=12.' in h.node.time_base_note()
        level, message, values = h.out.diagnostic('inputs')
        assert level == 1 and 'start it with -p use_sim_time:=true' in message
        assert values['time_base'] in message
    logged = [line for line in capfd.readouterr().err.splitlines() if 'stamped in sim' in line]
    assert len(logged) == 1


def test_wall_stamps_on_a_sim_clock_node_are_named() -> None:
    with running({'use_sim_time': True}) as h:
        spin_until(h.executor, h.vehicle.matched, 10.0, 'input subscriptions')
        for k in range(10):
            h.vehicle.publish_clock(50 * 10**9 + k * 10**7)
            h.vehicle.publish(time.time())
            spin_for(h.executor, 0.01)
        assert 'set use_sim_time:=false' in h.node.time_base_note()


# --- responsive whatever the step costs ---------------------------------------------------
def test_parameters_and_diagnostics_answer_while_a_step_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    with spinning({'stale_input_timeout_s': 2.0}) as h:
        model = h.node.model
        step = model.step
        in_step, release = threading.Event(), threading.Event()
        calls = []

        def slow_step(dt_s: float, wheels: Any) -> Any:
            calls.append(dt_s)
            if len(calls) == 1:
                # One slow step: the next ones run off the spin thread.
                time.sleep(0.05)
            else:
                in_step.set()
                release.wait(HELD_S)
            return step(dt_s, wheels)

        monkeypatch.setattr(model, 'step', slow_step)
        try:
            h.vehicle.drive_for(h.executor, 0.2)
            spin_until(h.executor, in_step.is_set, HELD_S, 'a step in progress')
            count = len(h.out.diagnostics)
            assert _get_parameter(h, 'update_rate_hz') == 100.0
            result = _set_parameter(h, 'soil.cohesion_kpa', 20.0)
            assert result.successful, result.reason
            assert _get_parameter(h, 'soil.cohesion_kpa') == 20.0
            _diagnostics_after(h, count, timeout_s=HELD_S)
            # Everything above was answered while the step was held.
            assert not release.is_set() and len(calls) == 2
        finally:
            release.set()
        h.wait_ticks(2, timeout_s=HELD_S)
        assert h.node.model.params['soil.cohesion_kpa'] == 20.0


def test_slow_steps_are_named_in_the_diagnostics(monkeypatch: pytest.MonkeyPatch) -> None:
    overrides = {'stale_input_timeout_s': 2.0, 'update_rate_hz': 50.0, 'wrench_rate_hz': 10.0}
    with spinning(overrides) as h:
        step = h.node.model.step

        def slow_step(dt_s: float, wheels: Any) -> Any:
            time.sleep(0.1)
            return step(dt_s, wheels)

        monkeypatch.setattr(h.node.model, 'step', slow_step)

        def says_so() -> bool:
            entry = h.out.diagnostic('loop')
            return entry is not None and 'the rate is not held' in entry[1]

        deadline = time.monotonic() + 10.0
        while not says_so() and time.monotonic() < deadline:
            h.vehicle.publish()
            spin_for(h.executor, 0.02)
        assert says_so(), h.out.diagnostic('loop')
        message = h.out.diagnostic('loop')[1]
        assert message.startswith('model step 1') and '> period 20 ms' in message


# --- save and load off the loop ------------------------------------------------------------
def test_the_loop_ticks_while_the_soil_state_is_written(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    state = tmp_path / 'soil.npz'
    with spinning({'soil_state_file': str(state), 'stale_input_timeout_s': 2.0}) as h:
        write = node_module.write_soil_state
        writing, release = threading.Event(), threading.Event()

        def slow_write(soil: Any, path: Any) -> None:
            writing.set()
            release.wait(HELD_S)
            write(soil, path)

        monkeypatch.setattr(node_module, 'write_soil_state', slow_write)
        h.vehicle.drive_for(h.executor, 0.5)
        from std_srvs.srv import Trigger

        client = h.tester.create_client(Trigger, '/terrain_soil/save_soil')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        try:
            spin_until(h.executor, writing.is_set, HELD_S, 'the write to start')
            ticks = h.node.loop_stats.ticks
            h.vehicle.drive_for(h.executor, 0.3)
            spin_until(
                h.executor,
                lambda: h.node.loop_stats.ticks > ticks + 10,
                HELD_S,
                'ticks while the state is written',
            )
            assert not future.done()
        finally:
            release.set()
        spin_until(h.executor, future.done, HELD_S, 'the save to answer')
        assert future.result().success, future.result().message
        assert state.is_file()
        h.tester.destroy_client(client)
        response = trigger(h.executor, h.tester, 'load_soil')
        assert response.success, response.message
