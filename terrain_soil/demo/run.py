"""
The terrain_soil demo: ``terrain-soil-demo [--vehicle stryker|ugv|m113] [--out DIR]``.

Starts the terrain node and the demo vehicle as subprocesses in a ROS domain
of their own on loopback only (:mod:`terrain_soil.ros.env`), lets the vehicle
(:mod:`terrain_soil.demo.vehicles`: the Stryker, a small skid-steer UGV from its URDF, or
a tracked M113) drive its default scenario (a figure-eight that crosses its own rut) in
closed loop with the node, records the node's outputs, and then writes into DIR the
output bag (the writer of :mod:`terrain_soil.bag.evaluate`), ``wheels.csv``,
``summary.json`` and the plots (the summary and plot functions of the bag
tool), and prints a per-wheel table. Subprocesses are stopped on every exit.

Time: the vehicle owns a simulated ``/clock`` and the node runs with
``use_sim_time``. The node then integrates exactly the time the vehicle
simulates, its stamps and the vehicle's agree, and a slow or loaded machine
only makes the demo take longer instead of changing the physics.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import signal
import subprocess
import sys
import time
from types import FrameType
from typing import Any

import numpy as np
from terrain_soil.bag.typestore import jazzy_typestore
from terrain_soil.bag.writer import OUTPUT_BAG_NAME
from terrain_soil.bridge.messages import decode_soil_map, decode_vehicle_totals
from terrain_soil.bridge.topics import load_topic_config, msg_config_dir, TopicSpec
from terrain_soil.core.params import NODE_NAME, ParamError, TerrainParams
from terrain_soil.core.results import VEHICLE_FIELDS
from terrain_soil.core.soil_codes import split_code_changes
from terrain_soil.core.terrain_map import load_terrain_map, TerrainMapError
from terrain_soil.demo.convoy import CONVOY_GAP_M
from terrain_soil.demo.scenarios import DEFAULT_SCENARIO, get_scenario, Rain, ScenarioError
from terrain_soil.demo.vehicles import (
    DEFAULT_VEHICLE,
    get_vehicle,
    load_demo_params,
    print_list,
    resolve_urdf_file,
    vehicle_names,
)
from terrain_soil.report.log import log_from_output_messages
from terrain_soil.report.outputs import write_outputs
from terrain_soil.report.summary import format_wheel_table, summarize
from terrain_soil.ros.env import loopback_env, reserve_domain_id, set_loopback_env

__all__ = ['DemoError', 'build_parser', 'main', 'run_demo']


class DemoError(RuntimeError):
    """The demo could not run (a process did not start or did not finish in time)."""


def default_params_file(vehicle: str = DEFAULT_VEHICLE) -> Path:
    """Return the vehicle's parameters file in ``config/`` of the installed share or the tree."""
    return msg_config_dir().parent / 'config' / get_vehicle(vehicle).params_file


def build_parser() -> argparse.ArgumentParser:
    """Build the ``terrain-soil-demo`` argument parser."""
    p = argparse.ArgumentParser(
        prog='terrain-soil-demo',
        description='Run the terrain node with the demo vehicle on a scenario (loopback only) and '
        "write the node's outputs, a per-wheel table, wheels.csv, summary.json and plots.",
    )
    p.add_argument(
        '--out', type=Path, default=Path('out/demo'), help='output folder (default out/demo)'
    )
    p.add_argument(
        '--vehicle',
        default=DEFAULT_VEHICLE,
        help=f'demo vehicle, one of {", ".join(vehicle_names())}: its parameters file and '
        f'scenario (default {DEFAULT_VEHICLE}; --list shows them)',
    )
    p.add_argument(
        '--params',
        type=Path,
        default=None,
        help="parameters file (default: the vehicle's, e.g. config/stryker_cl.yaml)",
    )
    p.add_argument(
        '--scenario', default=None, help="scenario (default: the vehicle's, e.g. figure_eight)"
    )
    p.add_argument(
        '--list', action='store_true', help='list the vehicles and the scenarios and exit'
    )
    p.add_argument(
        '--duration-s',
        type=float,
        default=None,
        help='cut the scenario after this much simulated time [s]',
    )
    p.add_argument(
        '--real-time-factor', type=float, default=1.0, help='simulated seconds per wall second [-]'
    )
    p.add_argument(
        '--timeout-s',
        type=float,
        default=None,
        help='wall-time limit of the drive (default: 3 x the scenario + 60 s) [s]',
    )
    p.add_argument(
        '--convoy', type=int, default=0, metavar='N',
        help='a convoy of N such vehicles (lead, v2, ...) on the scenario, --convoy-gap-m '
        'apart, served by one node (vehicles.names); prints the energy per vehicle',
    )
    p.add_argument(
        '--convoy-gap-m', type=float, default=CONVOY_GAP_M,
        help='path distance between the vehicles of --convoy [m]',
    )
    rain = p.add_argument_group("rain: change a terrain code's saturation during the drive")
    rain.add_argument('--rain-at-s', type=float, default=None,
                      help='simulated time of the change, after the first output [s]')
    rain.add_argument('--rain-code', default=None, help="terrain code's name in the map")
    rain.add_argument('--rain-saturation-pct', type=float, default=None,
                      help='its new degree of saturation [%%]')
    return p


def _rain(args: argparse.Namespace) -> Rain | None:
    given = (args.rain_at_s, args.rain_code, args.rain_saturation_pct)
    if all(v is None for v in given):
        return None
    if any(v is None for v in given):
        raise ParamError('--rain-at-s, --rain-code and --rain-saturation-pct go together')
    return Rain(*given)


def _check_rain(rain: Rain, params: TerrainParams) -> None:
    """Refuse a rain the node would refuse (no map, unknown code, value out of range)."""
    path = params['soil.map_file']
    try:
        terrain_map = load_terrain_map(Path(path).expanduser()) if path else None
    except TerrainMapError as err:
        raise ParamError(str(err)) from err
    split_code_changes({rain.parameter: rain.saturation_pct}, terrain_map)
    if rain.at_s < 0.0:
        raise ParamError(f'--rain-at-s must be >= 0, got {rain.at_s:g}')


class _Recorder:
    """This process's rclpy side: records the node's outputs and the vehicle's odometry."""

    def __init__(self, params: TerrainParams) -> None:
        from terrain_soil.ros.replay import OutputRecorder, SimTimeSidecar

        self._sidecar = SimTimeSidecar('terrain_soil_demo_recorder')
        self.outputs = OutputRecorder(self._sidecar.node, params, record_poses=True)
        self._sidecar.start()

    def wait_for_node(self, topic: str, timeout_s: float) -> None:
        if not self._sidecar.wait_for_publisher(topic, timeout_s):
            raise DemoError(
                f'the terrain node did not come up: nobody publishes {topic} after {timeout_s:g} s'
            )

    def set_parameter(self, name: str, value: Any) -> str | None:
        from terrain_soil.ros.parameters import set_remote_parameter

        return set_remote_parameter(self._sidecar.node, NODE_NAME, name, value)

    def close(self) -> None:
        self._sidecar.close()


def _stop(proc: subprocess.Popen[bytes] | None, timeout_s: float = 10.0) -> None:
    """SIGINT (a clean rclpy shutdown), then SIGKILL if it does not end."""
    if proc is None or proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=timeout_s)


def _rut_columns(maps: list[tuple[int, Any]], resolution_m: float) -> dict[str, np.ndarray]:
    """Soil columns from the node's soil-map clouds, the newest value of every column kept."""
    newest: dict[tuple[int, int], tuple[float, float, float]] = {}
    for _, cloud in maps:
        points = decode_soil_map(cloud)
        for x, y, rut in zip(points['x_m'], points['y_m'], points['rut_depth_m']):
            newest[(int(np.floor(x / resolution_m)), int(np.floor(y / resolution_m)))] = (
                x,
                y,
                rut,
            )
    values = np.array(list(newest.values()), dtype=float).reshape(-1, 3)
    return {'x_m': values[:, 0], 'y_m': values[:, 1], 'rut_depth_m': values[:, 2]}


def run_demo(
    out_dir: Path,
    params_file: Path,
    *,
    scenario: str = DEFAULT_SCENARIO,
    duration_s: float | None = None,
    real_time_factor: float = 1.0,
    timeout_s: float | None = None,
    rain: Rain | None = None,
    vehicle: str | None = None,
    stream: Any = sys.stdout,
) -> dict[str, Any]:
    """
    Run the node and the demo vehicle, record, and write the outputs.

    Parameters
    ----------
    out_dir : Path
        Output folder (created).
    params_file : Path
        Parameters of the node and the vehicle.
    scenario : str
        Scenario name.
    duration_s : float, optional
        Cut the scenario after this much simulated time [s].
    real_time_factor : float, default 1.0
        Simulated seconds per wall second [-].
    timeout_s : float, optional
        Wall-time limit of the drive [s].
    rain : Rain, optional
        A code's saturation set on the running node at ``rain.at_s``; the energy before
        and after is printed and goes into the summary (``rain``).
    vehicle : str, optional
        Name of the demo vehicle, for the summary (``vehicle``) and the printout.
    stream : file, default sys.stdout
        Where the table goes.

    Returns
    -------
    dict
        The summary.

    Raises
    ------
    DemoError
        When a process fails or the drive does not finish in time.

    """
    params = load_demo_params(params_file)
    # The node reads a relative URDF path from its working directory: give it an absolute one.
    urdf = resolve_urdf_file(params_file)
    plan = get_scenario(scenario)
    if rain is not None:
        _check_rain(rain, params)
    out_dir.mkdir(parents=True, exist_ok=True)
    domain = reserve_domain_id()
    # Set here, before rclpy starts in this process, and passed to both children.
    set_loopback_env(domain)
    env = loopback_env(domain)
    cfg = load_topic_config()
    node_cmd = [
        sys.executable,
        '-m',
        'terrain_soil.ros.node',
        '--ros-args',
        '--params-file',
        str(params_file),
        '-p',
        'use_sim_time:=true',
    ]
    if urdf is not None:
        node_cmd += ['-p', f'vehicle.urdf_file:={urdf}']
    vehicle_cmd = [
        sys.executable,
        '-m',
        'terrain_soil.demo.vehicle',
        '--scenario',
        plan.name,
        '--params',
        str(params_file),
        '--real-time-factor',
        str(real_time_factor),
    ]
    if duration_s is not None:
        vehicle_cmd += ['--duration-s', str(duration_s)]
    sim_s = (
        duration_s
        if duration_s is not None
        else plan.length_m / max(abs(leg.speed_m_s) for leg in plan.legs) + 10.0
    )
    limit_s = timeout_s if timeout_s is not None else 3.0 * sim_s / real_time_factor + 60.0
    logs = out_dir / 'logs'
    logs.mkdir(exist_ok=True)
    node_proc = vehicle_proc = None
    recorder = None
    try:
        with (
            open(logs / 'node.log', 'wb') as node_log,
            open(logs / 'vehicle.log', 'wb') as vehicle_log,
        ):
            node_proc = subprocess.Popen(
                node_cmd, env=env, stdout=node_log, stderr=subprocess.STDOUT
            )
            recorder = _Recorder(params)
            recorder.wait_for_node(cfg.wheel_snapshot.topic, 60.0)
            vehicle_proc = subprocess.Popen(
                vehicle_cmd, env=env, stdout=vehicle_log, stderr=subprocess.STDOUT
            )
            rain_ns = _drive(vehicle_proc, recorder, cfg.wheel_snapshot.topic, rain, limit_s)
            code = vehicle_proc.returncode
            if code is None:
                raise DemoError(
                    f'the drive did not finish within {limit_s:.0f} s of wall time; see {logs}'
                )
            if code != 0:
                raise DemoError(f'the demo vehicle exited with {code}; see {logs / "vehicle.log"}')
            if node_proc.poll() is not None:
                raise DemoError(
                    f'the terrain node exited with {node_proc.returncode}; see {logs / "node.log"}'
                )
            # The node's last outputs are still on their way.
            time.sleep(1.0)
            _stop(node_proc)
        recorder.close()
        recorded = recorder.outputs
        bag_path = recorded.write_bag(out_dir / OUTPUT_BAG_NAME)
    finally:
        _stop(vehicle_proc)
        _stop(node_proc)
        if recorder is not None:
            recorder.close()
    store = jazzy_typestore()

    def decode(spec: TopicSpec) -> list[tuple[int, Any]]:
        return [
            (t, store.deserialize_cdr(raw, spec.msg_type))
            for t, raw in recorded.messages[spec.topic]
        ]

    snapshots, totals = decode(cfg.wheel_snapshot), decode(cfg.vehicle_totals)
    if not snapshots:
        raise DemoError(f'the terrain node sent no snapshots; see {logs / "node.log"}')
    log = log_from_output_messages(
        params.wheel_names, snapshots, totals, poses=sorted(recorder.outputs.poses)
    )
    resolution = params['grid.resolution_m']
    columns = _rut_columns(decode(cfg.soil_map), resolution)
    span_s = (snapshots[-1][0] - snapshots[0][0]) * 1e-9
    summary = summarize(
        log,
        duration_s=span_s,
        rate_hz=params['update_rate_hz'],
        extra={
            'scenario': plan.name,
            **({'vehicle': vehicle} if vehicle else {}),
            'source': 'live: terrain_soil node with terrain_soil_demo_vehicle',
            'notes': ['input rejections are counted by the node (see its /diagnostics)'],
        },
    )

    if rain is not None:
        summary['rain'] = _rain_report(
            rain, rain_ns, _split_totals(rain_ns, totals, sorted(recorder.outputs.poses))
        )
    files = [bag_path] + write_outputs(
        out_dir, log, summary, None, title=plan.name, rut_columns=columns, resolution_m=resolution
    )
    print(
        f'{f"vehicle {vehicle}, " if vehicle else ""}scenario {plan.name}: {plan.description}',
        file=stream,
    )
    print(
        f'{summary["steps"]} node ticks over {span_s:.2f} s of simulated time, '
        f'{summary["distance_m"]:.2f} m driven, {1e-3 * summary["energy_j"]:.2f} kJ into the soil',
        file=stream,
    )
    print(format_wheel_table(summary), file=stream)
    if rain is not None:
        print(summary['rain']['text'], file=stream)
    print(f'wrote {", ".join(p.name for p in files)} to {out_dir}', file=stream)
    return summary


def _drive(
    vehicle: subprocess.Popen[bytes],
    recorder: _Recorder,
    topic: str,
    rain: Rain | None,
    limit_s: float,
) -> int | None:
    """Wait for the vehicle; set the rain on the node at its time. Return its time [ns]."""
    deadline = time.monotonic() + limit_s
    rain_ns = None
    while vehicle.poll() is None and time.monotonic() < deadline:
        stamps = recorder.outputs.messages[topic]
        if rain is not None and rain_ns is None and stamps:
            if (stamps[-1][0] - stamps[0][0]) * 1e-9 >= rain.at_s:
                rain_ns = stamps[-1][0]
                refused = recorder.set_parameter(rain.parameter, rain.saturation_pct)
                if refused is not None:
                    raise DemoError(f'the node refused the rain: {refused}')
        time.sleep(0.02)
    return rain_ns


def _split_totals(split_ns: int | None, totals: list, poses: list) -> list[dict[str, float]]:
    """Energy into the soil and path driven before and after ``split_ns`` (the rain)."""
    if split_ns is None or not totals:
        return []
    energy = VEHICLE_FIELDS.index('total_energy_j')
    # The node's running total: its value at the split divides the drive exactly.
    at = [decode_vehicle_totals(m)[1][energy] for t, m in totals if t < split_ns]
    split_j, end_j = (at[-1] if at else 0.0), decode_vehicle_totals(totals[-1][1])[1][energy]
    xy = np.array([(p[1], p[2]) for p in poses], dtype=float).reshape(-1, 2)
    steps = np.hypot(*np.diff(xy, axis=0).T)
    before = np.array([p[0] < split_ns for p in poses[1:]], dtype=bool)
    rows = []
    for energy_j, distance_m in ((split_j, steps[before].sum()),
                                 (end_j - split_j, steps[~before].sum())):
        rows.append({'energy_j': float(energy_j), 'distance_m': float(distance_m),
                     'energy_j_per_m': float(energy_j / distance_m) if distance_m else 0.0})
    return rows


def _rain_report(rain: Rain, rain_ns: int | None, rows: list[dict[str, float]]) -> dict:
    """Energy and distance before and after the rain, and a line that says them."""
    if rain_ns is None or len(rows) < 2:
        return {'text': f'rain at {rain.at_s:g} s: the drive ended before it', **vars(rain)}
    text = (
        f'rain at {rain.at_s:g} s ({rain.parameter} := {rain.saturation_pct:g}): before '
        f'{1e-3 * rows[0]["energy_j"]:.2f} kJ over {rows[0]["distance_m"]:.1f} m '
        f'({rows[0]["energy_j_per_m"]:.0f} J/m), after {1e-3 * rows[1]["energy_j"]:.2f} kJ '
        f'over {rows[1]["distance_m"]:.1f} m ({rows[1]["energy_j_per_m"]:.0f} J/m)'
    )
    return {'text': text, **vars(rain), 'before': rows[0], 'after': rows[1]}


def _raise_exit(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


def _run_convoy(args: argparse.Namespace, vehicle: Any) -> int:
    """Run ``--convoy N`` (its module imports this one, hence imported here)."""
    from terrain_soil.demo.convoy_run import run_convoy

    if _rain(args) is not None:
        raise ParamError('--rain-* drives one vehicle; leave out --convoy')
    run_convoy(
        args.out,
        args.params or default_params_file(vehicle.name),
        args.convoy,
        gap_m=args.convoy_gap_m,
        scenario=args.scenario or vehicle.scenario,
        vehicle=vehicle.name,
        duration_s=args.duration_s,
        real_time_factor=args.real_time_factor,
        timeout_s=args.timeout_s,
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``terrain-soil-demo``; 0 on success, 2 for bad options, 1 when the run fails."""
    args = build_parser().parse_args(argv)
    if args.list:
        print_list()
        return 0
    # SIGTERM unwinds like Ctrl-C, so the finally blocks stop the subprocesses.
    signal.signal(signal.SIGTERM, _raise_exit)
    try:
        vehicle = get_vehicle(args.vehicle)
        if args.convoy:
            return _run_convoy(args, vehicle)
        run_demo(
            args.out,
            args.params or default_params_file(vehicle.name),
            scenario=args.scenario or vehicle.scenario,
            vehicle=vehicle.name,
            duration_s=args.duration_s,
            real_time_factor=args.real_time_factor,
            timeout_s=args.timeout_s,
            rain=_rain(args),
        )
    except (ParamError, ScenarioError) as err:
        print(f'terrain-soil-demo: error: {err}', file=sys.stderr)
        return 2
    except DemoError as err:
        print(f'terrain-soil-demo: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
