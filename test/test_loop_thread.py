"""
The node's loop thread: ticks on a steady clock beside the executor, and stops cleanly.

Unit tests of :class:`terrain_soil.ros.loop_thread.LoopThread` and its lattice, then
the node spun as ``terrain_soil_node`` spins it (:func:`terrain_soil.ros.node.spin`,
in a thread of this process, with a test node on an executor of its own) and one
test of the node process. Assertions are on counts and order, never on timing.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import math
import os
import signal
import threading
import time
from typing import Any

import node_harness
from node_harness import Harness
import pytest
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_test_utils import (
    call_service,
    fresh_context,
    node_command,
    OutputCollector,
    spin_until,
    start_process,
    trigger,
)
from terrain_soil.ros.loop_thread import deadline_after, InputHandoff, LoopThread

# Bound of every wait [s].
WAIT_S = 20.0


def _wait(predicate: Any, what: str, timeout_s: float = WAIT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.002)


# --- the lattice and the thread -----------------------------------------------------------------
@pytest.mark.parametrize(
    ('now_s', 'expected'),
    [
        (10.0, (1, 10.5)),  # at the origin: the first point after it
        (10.2, (1, 10.5)),
        (10.5, (2, 11.0)),  # on a point: the next one
        (11.74, (4, 12.0)),  # late by more than a period: the points passed are skipped
        (9.0, (1, 10.5)),  # before the origin (a clock read early): still point 1
    ],
)
def test_deadline_after_is_the_next_lattice_point(now_s: float, expected: tuple) -> None:
    k, deadline_s = deadline_after(10.0, 0.5, now_s)
    assert (k, deadline_s) == (expected[0], pytest.approx(expected[1]))


def test_deadlines_do_not_drift_over_many_periods() -> None:
    # 1 kHz for an hour: the deadline is origin + k * period, not a sum of periods.
    k, deadline_s = deadline_after(0.0, 0.001, 3600.0 - 0.0004)
    assert k == 3_600_000 and deadline_s == pytest.approx(3600.0, abs=1e-9)


def test_the_thread_ticks_until_stopped() -> None:
    calls: list[int] = []
    thread = LoopThread(lambda: calls.append(len(calls)), 0.001)
    thread.start()
    try:
        _wait(lambda: len(calls) >= 20, '20 ticks')
    finally:
        assert thread.stop()
    count = len(calls)
    assert not thread.running and thread.ticks == count
    assert calls == list(range(count))
    time.sleep(0.01)
    assert len(calls) == count


def test_an_overrun_is_followed_at_once_and_missed_deadlines_are_skipped() -> None:
    period_s = 0.001
    now_s = [0.0]
    starts_s: list[float] = []

    def clock() -> float:
        # Simulated time: each read advances it by 1 us, a tick by its work.
        now_s[0] += 1e-6
        return now_s[0]

    def tick() -> None:
        starts_s.append(now_s[0])
        # The second tick works 2.5 periods, the others 0.2.
        now_s[0] += (2.5 if len(starts_s) == 2 else 0.2) * period_s
        if len(starts_s) == 6:
            thread.stop()

    thread = LoopThread(tick, period_s, clock=clock)
    thread.start()
    _wait(lambda: not thread.running, 'six ticks')
    # 1, 2 on the lattice; 3 at once after the overrun (4.5 ms); 4 ms skipped; 5, 6, 7.
    expected_ms = [1.0, 2.0, 4.5, 5.0, 6.0, 7.0]
    assert [1e3 * t for t in starts_s] == pytest.approx(expected_ms, abs=0.01)
    assert thread.ticks == 6 and thread.skipped == 1


def test_an_exception_in_a_tick_does_not_end_the_thread() -> None:
    calls: list[int] = []
    errors: list[Exception] = []

    def tick() -> None:
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError('step failed')

    thread = LoopThread(tick, 0.001, on_error=errors.append)
    thread.start()
    try:
        _wait(lambda: len(calls) >= 10, '10 ticks')
        assert thread.running
    finally:
        assert thread.stop()
    assert [str(e) for e in errors] == ['step failed'] and thread.errors == 1


def test_the_thread_hands_over_while_it_should_not_tick() -> None:
    wall = threading.Event()
    modes: list[bool] = []
    calls: list[int] = []
    thread = LoopThread(
        lambda: calls.append(1), 0.001, should_tick=wall.is_set, on_mode=modes.append
    )
    thread.start()
    try:
        _wait(lambda: modes == [False], 'the hand-over to the timer')
        time.sleep(0.01)
        assert calls == [] and not thread.driving
        wall.set()
        _wait(lambda: len(calls) >= 5, '5 ticks')
        assert modes == [False, True] and thread.driving
    finally:
        assert thread.stop()
    # A stop is no hand-over: the node is going down.
    assert modes == [False, True] and not thread.driving


def test_the_thread_ends_when_its_context_does() -> None:
    alive = threading.Event()
    alive.set()
    thread = LoopThread(lambda: None, 0.001, alive=alive.is_set)
    thread.start()
    _wait(lambda: thread.ticks >= 3, '3 ticks')
    alive.clear()
    _wait(lambda: not thread.running, 'the thread to end')
    assert thread.stop()


def test_a_new_period_is_taken_while_running() -> None:
    thread = LoopThread(lambda: None, 0.001)
    thread.start()
    try:
        _wait(lambda: thread.ticks >= 3, '3 ticks')
        thread.period_s = 0.002
        ticks = thread.ticks
        _wait(lambda: thread.ticks >= ticks + 3, '3 more ticks')
        assert thread.period_s == 0.002
        with pytest.raises(ValueError, match='positive'):
            thread.period_s = 0.0
    finally:
        assert thread.stop()


def test_inputs_queue_while_the_core_is_held_and_keep_their_order() -> None:
    lock = threading.Lock()
    handoff = InputHandoff(lock)
    taken: list[str] = []

    def take(name: str) -> str:
        taken.append(name)
        return name.upper()

    assert handoff.take('joint_states', take, 'a') == ('joint_states', 'A')
    with lock:
        # A step holds the core: queued, not waited for.
        assert handoff.take('odometry', take, 'b') is None
    # One queued already: the next queues too, so that it cannot overtake.
    assert handoff.take('joint_states', take, 'c') is None
    assert taken == ['a']
    with lock:
        assert handoff.drain() == [('odometry', 'B'), ('joint_states', 'C')]
    assert taken == ['a', 'b', 'c'] and handoff.drain() == []


# --- the node, spun as main() spins it ----------------------------------------------------------
@contextmanager
def spinning(overrides: dict[str, Any] | None = None) -> Iterator[Harness]:
    """Spin the node as main() does in a thread, beside a test node here."""
    values = {'loop_thread': True, **(overrides or {})}
    with node_harness.spinning(values, tester_name='loop_thread_tester') as h:
        yield h
    assert not h.node.loop_thread.running


def test_the_loop_thread_ticks_the_node_and_the_timer_is_idle() -> None:
    with spinning({'update_rate_hz': 200.0, 'stale_input_timeout_s': 2.0}) as h:
        _wait(lambda: h.node.loop_thread.driving, 'the loop thread to drive')
        h.vehicle.drive_for(h.executor, 0.5)
        h.wait_ticks(20)
        loop = h.node.loop_thread
        assert loop.running and loop.period_s == pytest.approx(1.0 / 200.0)
        assert h.node._ticker.timer.is_canceled()
        # Every tick of the node was one of the thread's.
        assert 20 <= h.node.loop_stats.ticks <= loop.ticks
        times = [s.time_s for s in h.out.snapshots]
        # Model time (still before the first inputs) never goes back, in arrival order.
        assert len(times) > 10 and all(b >= a for a, b in zip(times, times[1:]))
        assert times[-1] > times[0]
        assert h.node.model.time_s > 0.0
        count = len(h.out.diagnostics)
        spin_until(h.executor, lambda: len(h.out.diagnostics) > count, WAIT_S, 'diagnostics')
        values = h.out.diagnostic('loop')[2]
        assert values['ticked_by'] == 'loop thread'
        # The node's own period error of the window (its computation: test_node_faults).
        assert 0.0 <= float(values['period_error_p99_ms']) < math.inf


def test_a_rate_change_moves_the_thread_and_keeps_the_timer_idle() -> None:
    with spinning({'update_rate_hz': 100.0}) as h:
        _wait(lambda: h.node.loop_thread.driving, 'the loop thread to drive')
        client = h.tester.create_client(SetParameters, '/terrain_soil/set_parameters')
        request = SetParameters.Request(
            parameters=[Parameter('update_rate_hz', value=250.0).to_parameter_msg()]
        )
        (result,) = call_service(h.executor, client, request).results
        assert result.successful, result.reason
        assert h.node.loop_thread.period_s == pytest.approx(1.0 / 250.0)
        assert h.node.timer_period_s == pytest.approx(1.0 / 250.0)
        assert h.node._ticker.timer.is_canceled()
        ticks = h.node.loop_thread.ticks
        h.wait_ticks(5)
        assert h.node.loop_thread.ticks >= ticks + 5


def test_a_parameter_change_and_a_save_while_ticking(tmp_path: Any) -> None:
    state = tmp_path / 'soil.npz'
    overrides = {
        'update_rate_hz': 500.0,
        'soil_state_file': str(state),
        'stale_input_timeout_s': 2.0,
    }
    with spinning(overrides) as h:
        _wait(lambda: h.node.loop_thread.driving, 'the loop thread to drive')
        h.vehicle.drive_for(h.executor, 0.5)
        client = h.tester.create_client(SetParameters, '/terrain_soil/set_parameters')
        request = SetParameters.Request(
            parameters=[Parameter('soil.cohesion_kpa', value=20.0).to_parameter_msg()]
        )
        (result,) = call_service(h.executor, client, request).results
        assert result.successful, result.reason
        h.vehicle.drive_for(h.executor, 0.2)
        h.wait_ticks(3)
        assert h.node.model.params['soil.cohesion_kpa'] == 20.0
        ticks = h.node.loop_thread.ticks
        response = trigger(h.executor, h.tester, 'save_soil')
        assert response.success, response.message
        assert state.is_file()
        h.vehicle.drive_for(h.executor, 0.2)
        assert h.node.loop_thread.ticks > ticks
        response = trigger(h.executor, h.tester, 'load_soil')
        assert response.success, response.message
        h.wait_ticks(3)
        assert h.node.loop_stats.callback_errors == 0


def test_an_exception_in_a_tick_is_counted_and_the_node_ticks_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    with spinning({'update_rate_hz': 200.0}) as h:
        _wait(lambda: h.node.loop_thread.driving, 'the loop thread to drive')
        core_tick = h.node.core.tick
        calls: list[int] = []

        def tick(now_ns: int) -> Any:
            calls.append(1)
            if len(calls) == 2:
                raise RuntimeError('broken step')
            return core_tick(now_ns)

        monkeypatch.setattr(h.node.core, 'tick', tick)
        _wait(lambda: len(calls) >= 10, '10 ticks')
        assert h.node.loop_thread.running
        assert h.node.loop_stats.callback_errors == 1
        assert 'tick: RuntimeError: broken step' in h.node.loop_stats.last_callback_error


def test_under_sim_time_the_timer_follows_clock_not_the_thread() -> None:
    with spinning({'use_sim_time': True}) as h:
        _wait(lambda: h.node.loop_thread.running, 'the loop thread to start')
        spin_until(h.executor, h.vehicle.matched, WAIT_S, 'input subscriptions')
        period_ns = 10**7
        for k in range(20):
            now_ns = 50 * 10**9 + k * period_ns
            h.vehicle.publish_clock(now_ns)
            h.vehicle.publish(now_ns * 1e-9)
            spin_until(
                h.executor,
                lambda: h.node.loop_stats.last_tick_s == pytest.approx(now_ns * 1e-9),
                WAIT_S,
                f'the tick at sim time {now_ns * 1e-9:.2f} s',
            )
        assert h.node.loop_thread.ticks == 0 and not h.node.loop_thread.driving


# --- the node process --------------------------------------------------------------------------
def test_ctrl_c_stops_the_node_process_at_1_khz_cleanly() -> None:
    args = node_command(
        'grid.resolution_m:=0.1',
        'update_rate_hz:=1000.0',
        'loop_thread:=true',
        'wrench_rate_hz:=20.0',
    )
    proc = start_process(args, os.environ)
    context = fresh_context()
    tester = rclpy.create_node('loop_thread_process_tester', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(tester)
    try:
        collector = OutputCollector(tester, [])
        spin_until(
            executor,
            lambda: collector.out.diagnostic('loop') is not None or not proc.alive,
            30.0,
            'diagnostics of the node process',
        )
        assert proc.alive, proc.output()[1][-2000:]
        assert collector.out.diagnostic('loop')[2]['ticked_by'] == 'loop thread'
        proc.popen.send_signal(signal.SIGINT)
        code = proc.wait(20.0)
    finally:
        executor.shutdown()
        tester.destroy_node()
        rclpy.try_shutdown(context=context)
        _, stderr = proc.stop()
    assert code == 0, stderr[-2000:]
    assert 'Traceback' not in stderr and 'callback failed' not in stderr, stderr[-2000:]


def test_without_loop_thread_the_timer_ticks_as_before() -> None:
    """The default (loop_thread false): spin() leaves the thread off and the timer ticks."""
    with node_harness.spinning({'update_rate_hz': 200.0}, tester_name='timer_tester') as h:
        h.vehicle.drive_for(h.executor, 0.3)
        h.wait_ticks(5)
        assert not h.node.loop_thread.running and h.node.loop_thread.ticks == 0
        assert len(h.out.snapshots) >= 5
