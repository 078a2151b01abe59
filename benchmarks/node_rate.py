r"""
Benchmark of the terrain_soil node loop across processes.

Starts the node (its console script) as a separate process at each update rate
and, from this process, feeds it the Stryker on a 30 m circle at 3 m/s and
listens to its all-wheel snapshot. For every run it prints: the achieved rate
(node side, from its diagnostics, and as received here), the p50 and p99 tick
period and the p99 period error (node side: the model-time increments of the
snapshots, which are the node clock's tick intervals; without model steps, as
received here), the node's own p99 period error (from its diagnostics: the node
clock between ticks against the period, the worst of its 1 s windows), the input-to-output
latency (from publishing a JointState whose spin rates step to the first
snapshot received whose slip shows it: transport in, wait for the tick, model
step, publishing, transport out), the node's CPU use in % of one core (from
/proc/<pid>/stat) and its mean model step and tick work times.

Three configurations separate the loop's own cost from the model's:
``no inputs`` (the loop publishes zero forces, no model step), ``grid 0.1 m``
and ``grid 0.05 m`` (the default grid). Usage::

    .venv/bin/python benchmarks/node_rate.py                      # all, 100/500/1000 Hz
    .venv/bin/python benchmarks/node_rate.py --rates 500 --duration-s 10 \
        --configs "grid 0.1 m" --params model.cerruti:=false
    .venv/bin/python benchmarks/node_rate.py --rates 500 --vehicles 4   # a fleet of four

With ``--vehicles N`` the node serves N Strykers named v1 ... vN (``vehicles.names``),
25 m apart on the circle; the table's rates and periods are the first vehicle's snapshots.

With ``--beside-model`` a process beside the node steps the model at 5 cm without pause
for the whole run: the load that a model moved to a process of its own (on the second
core) would put beside the node's loop, to see whether the loop itself still holds its rate.

All DDS traffic stays on loopback, in a domain of this process (terrain_soil.ros.env).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass, field
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

# First: sets the loopback DDS environment, which the RMW reads when rclpy starts.
from bench_loopback import ROS_DOMAIN_ID
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.results import WHEEL_FIELDS
from terrain_soil.ros.diagnostics import period_error_p99_s

REPO = Path(__file__).resolve().parents[1]
NODE_EXECUTABLE = Path(sys.executable).parent / 'terrain_soil_node'
PARAMS_FILE = REPO / 'config' / 'stryker_cl.yaml'
CONFIGS = {
    'no inputs': {'inputs': False, 'params': []},
    'grid 0.1 m': {'inputs': True, 'params': ['grid.resolution_m:=0.1']},
    'grid 0.05 m': {'inputs': True, 'params': []},
}
SPEED_M_S = 3.0
RADIUS_M = 30.0
# Drive slip alternates between these every TOGGLE_S; the snapshot's slip follows at once.
SLIPS = (0.05, 0.15)
TOGGLE_S = 0.25
INPUT_RATE_HZ = 100.0
# Path distance between the vehicles of --vehicles N [m].
FLEET_SPACING_M = 25.0
SLIP_COLUMN = WHEEL_FIELDS.index('slip')
FORCE_Z_COLUMN = WHEEL_FIELDS.index('force_z_n')


@dataclass
class Run:
    """What one benchmark run measured."""

    config: str
    rate_hz: float
    node_rate_hz: float = float('nan')
    received_rate_hz: float = float('nan')
    period_p50_ms: float = float('nan')
    period_p99_ms: float = float('nan')
    period_error_p99_ms: float = float('nan')
    node_period_error_p99_ms: float = float('nan')
    latency_p50_ms: float = float('nan')
    latency_p99_ms: float = float('nan')
    cpu_pct: float = float('nan')
    step_ms: float = float('nan')
    work_ms: float = float('nan')
    overruns: int = 0
    ticked_by: str = '-'
    notes: list[str] = field(default_factory=list)


def _cpu_s(pid: int) -> float:
    """User plus system CPU time of a process [s]."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


class Bench:
    """Feeds the node the circle drive and times its snapshots, in this process."""

    def __init__(
        self, node: rclpy.node.Node, params: TerrainParams, inputs: bool, vehicles: int = 0
    ) -> None:
        config = load_topic_config()
        names = [f'v{k + 1}' for k in range(vehicles)] or ['']
        fleet = [config.for_vehicle(n) for n in names]
        topics = fleet[0]
        self.node = node
        self.params = params
        self.inputs = inputs
        self.inputs_of = [
            (
                node.create_publisher(JointState, t.joint_states.topic, qos_profile_sensor_data),
                node.create_publisher(Odometry, t.odometry.topic, qos_profile_sensor_data),
                # 25 m apart on the circle.
                -k * FLEET_SPACING_M / RADIUS_M,
            )
            for k, t in enumerate(fleet)
        ]
        self.joints, self.odom, _ = self.inputs_of[0]
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(
            Float64MultiArray, topics.wheel_snapshot.topic, self._on_snapshot, reliable
        )
        node.create_subscription(
            DiagnosticArray, topics.diagnostics.topic, self._on_diagnostics, reliable
        )
        self.recording = False
        self.snapshots: list[tuple[float, float, float, bool]] = []
        self.loop_diagnostics: list[dict[str, str]] = []
        self.toggles: list[tuple[float, int]] = []
        self._slip_level = 0
        self._start_s = time.perf_counter()
        self._next_toggle_s = self._start_s + TOGGLE_S
        wheel_y_m = np.asarray(params['vehicle.wheel_y_m'])
        rolling_radius_m = params.tire_radius_m - params['vehicle.tire_deflection_m']
        self._rolling_spin = (SPEED_M_S - SPEED_M_S / RADIUS_M * wheel_y_m) / rolling_radius_m
        if inputs:
            node.create_timer(1.0 / INPUT_RATE_HZ, self._publish)

    def _publish(self) -> None:
        now = time.perf_counter()
        if now >= self._next_toggle_s:
            self._slip_level = 1 - self._slip_level
            self._next_toggle_s += TOGGLE_S
            if self.recording:
                self.toggles.append((now, self._slip_level))
        stamp = self.node.get_clock().now()
        t_s = now - self._start_s
        for joints, odometry, phase in self.inputs_of:
            turned = SPEED_M_S / RADIUS_M * t_s + phase
            joint = JointState(
                name=list(self.params['vehicle.spin_joint_names']),
                velocity=list((1.0 + SLIPS[self._slip_level]) * self._rolling_spin),
            )
            joint.header.stamp = stamp.to_msg()
            odom = Odometry()
            odom.header.stamp = stamp.to_msg()
            odom.header.frame_id = 'odom'
            odom.pose.pose.position.x = 10.0 + RADIUS_M * np.sin(turned)
            odom.pose.pose.position.y = 5.0 + RADIUS_M * (1.0 - np.cos(turned))
            odom.pose.pose.orientation.z = float(np.sin(turned / 2.0))
            odom.pose.pose.orientation.w = float(np.cos(turned / 2.0))
            odom.twist.twist.linear.x = SPEED_M_S
            odom.twist.twist.angular.z = SPEED_M_S / RADIUS_M
            joints.publish(joint)
            odometry.publish(odom)

    def _on_snapshot(self, msg: Float64MultiArray) -> None:
        if not self.recording:
            return
        received = time.perf_counter()
        data = msg.data
        offset = msg.layout.data_offset
        stepped = data[offset + FORCE_Z_COLUMN] > 0.0
        self.snapshots.append(
            (received, float(data[0]), float(data[offset + SLIP_COLUMN]), stepped)
        )

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if not self.recording:
            return
        for status in msg.status:
            if status.name.endswith(': loop'):
                self.loop_diagnostics.append({kv.key: kv.value for kv in status.values})

    def latencies_s(self) -> np.ndarray:
        """Input-to-output latency of every toggle of the slip [s]."""
        out = []
        threshold = 0.5 * (SLIPS[0] + SLIPS[1]) / (1.0 + 0.5 * (SLIPS[0] + SLIPS[1]))
        snaps = [(r, s) for r, _, s, stepped in self.snapshots if stepped]
        for toggle_s, level in self.toggles:
            for received_s, slip in snaps:
                if received_s > toggle_s and (slip > threshold) == (level == 1):
                    out.append(received_s - toggle_s)
                    break
        return np.asarray(out)


def run_one(
    config: str,
    rate_hz: float,
    duration_s: float,
    extra_params: Sequence[str],
    warmup_s: float,
    vehicles: int = 0,
) -> Run:
    """Start the node at ``rate_hz`` in ``config``, measure for ``duration_s``, stop it."""
    spec = CONFIGS[config]
    fleet = [f'vehicles.names:=[{",".join(f"v{k + 1}" for k in range(vehicles))}]']
    params_args = [
        f'update_rate_hz:={rate_hz!r}',
        f'wrench_rate_hz:={min(100.0, rate_hz)!r}',
        'stale_input_timeout_s:=0.5',
        *(fleet if vehicles else []),
        *spec['params'],
        *extra_params,
    ]
    args = [str(NODE_EXECUTABLE), '--ros-args', '--params-file', str(PARAMS_FILE)]
    for p in params_args:
        args += ['-p', p]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.context.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('node_rate_bench', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    result = Run(f'{config}, {vehicles} vehicles' if vehicles else config, rate_hz)
    try:
        bench = Bench(node, TerrainParams.from_mapping(), spec['inputs'], vehicles)
        deadline = time.monotonic() + 30.0
        while bench.joints.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + warmup_s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        bench.recording = True
        cpu0, wall0 = _cpu_s(proc.pid), time.perf_counter()
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        cpu1, wall1 = _cpu_s(proc.pid), time.perf_counter()
        bench.recording = False
        result.cpu_pct = 100.0 * (cpu1 - cpu0) / (wall1 - wall0)
        result.received_rate_hz = len(bench.snapshots) / (wall1 - wall0)
        stepped = [(r, t) for r, t, _, s in bench.snapshots if s]
        if len(stepped) > 10:
            periods = np.diff([t for _, t in stepped])
            periods = periods[periods > 0.0]
            result.period_p50_ms = 1e3 * float(np.percentile(periods, 50))
            result.period_p99_ms = 1e3 * float(np.percentile(periods, 99))
            result.period_error_p99_ms = 1e3 * period_error_p99_s(periods, 1.0 / rate_hz)
        else:
            received = np.diff([r for r, _, _, _ in bench.snapshots])
            if len(received) > 10:
                result.period_p50_ms = 1e3 * float(np.percentile(received, 50))
                result.period_p99_ms = 1e3 * float(np.percentile(received, 99))
                result.period_error_p99_ms = 1e3 * period_error_p99_s(received, 1.0 / rate_hz)
                result.notes.append('period as received here (no model steps)')
        latencies = bench.latencies_s()
        if len(latencies):
            result.latency_p50_ms = 1e3 * float(np.percentile(latencies, 50))
            result.latency_p99_ms = 1e3 * float(np.percentile(latencies, 99))
        diags = bench.loop_diagnostics[1:] or bench.loop_diagnostics
        if diags:
            result.node_rate_hz = float(np.mean([float(d['achieved_rate_hz']) for d in diags]))
            steps = [
                float(d['step_time_mean_ms']) for d in diags if float(d['step_time_mean_ms']) > 0
            ]
            result.step_ms = float(np.mean(steps)) if steps else 0.0
            result.work_ms = float(np.mean([float(d['tick_work_mean_ms']) for d in diags]))
            result.overruns = sum(int(d['overruns']) for d in diags)
            # Node side, from its own clock: the worst of its 1 s windows (older nodes: none).
            node_errors = [
                float(d['period_error_p99_ms']) for d in diags if 'period_error_p99_ms' in d
            ]
            if node_errors:
                result.node_period_error_p99_ms = max(node_errors)
            # What called the ticks: the node's loop thread, or its timer (older nodes).
            result.ticked_by = diags[-1].get('ticked_by', 'timer')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return result


def table(runs: Sequence[Run]) -> str:
    """Format the runs as a markdown table."""
    head = (
        '| config | target Hz | node Hz | received Hz | p50 period ms | p99 period ms | '
        'p99 period error ms | node p99 period error ms | latency p50 ms | latency p99 ms | '
        'CPU % core | step ms | tick work ms | overruns |'
    )
    lines = [head, '|' + '---|' * (head.count('|') - 1)]

    def f(v: float, digits: int = 2) -> str:
        return '-' if v != v else f'{v:.{digits}f}'

    for r in runs:
        lines.append(
            f'| {r.config} | {r.rate_hz:g} | {f(r.node_rate_hz, 1)} | '
            f'{f(r.received_rate_hz, 1)} | {f(r.period_p50_ms)} | {f(r.period_p99_ms)} | '
            f'{f(r.period_error_p99_ms)} | {f(r.node_period_error_p99_ms)} | '
            f'{f(r.latency_p50_ms)} | {f(r.latency_p99_ms)} | '
            f'{f(r.cpu_pct, 0)} | {f(r.step_ms)} | {f(r.work_ms)} | {r.overruns} |'
        )
    return '\n'.join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Run every configuration at every rate and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[100.0, 500.0, 1000.0])
    parser.add_argument('--configs', nargs='+', default=list(CONFIGS), choices=list(CONFIGS))
    parser.add_argument('--duration-s', type=float, default=5.0)
    parser.add_argument('--warmup-s', type=float, default=2.0)
    parser.add_argument(
        '--params', nargs='*', default=[], help='extra node parameters NAME:=VALUE for every run'
    )
    parser.add_argument(
        '--vehicles',
        type=int,
        default=0,
        help='serve N Strykers v1 ... vN 25 m apart (vehicles.names); 0: one unnamed vehicle',
    )
    parser.add_argument(
        '--beside-model', action='store_true',
        help='run a process beside the node that steps the model (5 cm) without pause: the '
        'load a model process on the second core would add',
    )
    args = parser.parse_args(argv)
    print(f'ROS domain {ROS_DOMAIN_ID}, loopback only', file=sys.stderr, flush=True)
    beside = start_model_beside() if args.beside_model else None
    try:
        runs = run_all(args)
    finally:
        if beside is not None:
            beside.kill()
            beside.wait()
    print(table(runs))
    notes = {n for r in runs for n in r.notes}
    notes |= {f'ticks called by the node {r.ticked_by}' for r in runs if r.ticked_by != '-'}
    if beside is not None:
        notes.add('a process beside the node stepped the model without pause (--beside-model)')
    for note in sorted(notes):
        print(f'\nnote: {note}')
    return 0


def start_model_beside() -> subprocess.Popen:
    """Start a process that steps the Stryker model at 5 cm until killed (no DDS)."""
    script = (
        'import numpy as np\n'
        'from terrain_soil.core.model import TerrainModel\n'
        'from terrain_soil.core.params import TerrainParams\n'
        'from terrain_soil.core.vehicle import wheel_states_from_vehicle\n'
        f'p = TerrainParams.from_yaml({str(PARAMS_FILE)!r})\n'
        'm = TerrainModel(p)\n'
        'spin = np.full(len(p.wheel_names), 3.15 / m.rolling_radius_m)\n'
        'i = 0\n'
        'while True:\n'
        '    m.step(0.001, wheel_states_from_vehicle(p, x_m=0.003 * i, y_m=0.0, yaw_rad=0.0,'
        ' vx_m_s=3.0, vy_m_s=0.0, yaw_rate_rad_s=0.0, spin_rad_s=spin))\n'
        '    i += 1\n'
    )
    return subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.DEVNULL)


def run_all(args: argparse.Namespace) -> list:
    """Run every configuration at every rate; return the runs."""
    runs = []
    for config in args.configs:
        for rate in args.rates:
            run = run_one(
                config, rate, args.duration_s, args.params, args.warmup_s, args.vehicles
            )
            print(
                f'{config} @ {rate:g} Hz: node {run.node_rate_hz:.1f} Hz, '
                f'CPU {run.cpu_pct:.0f} %, ticked by the {run.ticked_by}',
                file=sys.stderr,
                flush=True,
            )
            runs.append(run)
    return runs


if __name__ == '__main__':
    sys.exit(main())
