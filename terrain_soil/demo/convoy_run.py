"""
The convoy run of ``terrain-soil-demo --convoy N``: several vehicles, one node, one soil.

Starts the terrain node with ``vehicles.names: [lead, v2, ...]`` (every vehicle the
parameters file's own ``vehicle.*``, ``vehicles.params_files: ['']``) and one demo vehicle
process that drives them all on one ``/clock`` (:mod:`terrain_soil.demo.convoy`), records
each vehicle's output topics and odometry, and writes one output bag with every vehicle's
topics, wheels.csv (wheels ``<vehicle>/<wheel>``), summary.json with a ``vehicles``
section, the plots, and a table of energy per vehicle. Each vehicle's numbers come from its
own :class:`~terrain_soil.report.log.ResultLog`, built from its own topics.
"""

from __future__ import annotations

import math
from pathlib import Path
import subprocess
import sys
import time
from typing import Any

import numpy as np
from terrain_soil.bag.typestore import jazzy_typestore
from terrain_soil.bag.writer import OUTPUT_BAG_NAME
from terrain_soil.bridge.messages import decode_vehicle_totals, decode_wheel_snapshot
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.results import VEHICLE_FIELDS, WHEEL_FIELDS
from terrain_soil.demo.convoy import CONVOY_GAP_M, convoy_plan
from terrain_soil.demo.run import _rut_columns, _stop, DemoError
from terrain_soil.demo.scenarios import get_scenario
from terrain_soil.demo.vehicles import load_demo_params, resolve_urdf_file
from terrain_soil.report.fleet_log import vehicles_section
from terrain_soil.report.log import log_from_output_messages, ResultLog
from terrain_soil.report.outputs import write_outputs
from terrain_soil.report.summary import format_wheel_table, summarize
from terrain_soil.ros.env import loopback_env, reserve_domain_id, set_loopback_env

__all__ = ['ConvoyRecorder', 'convoy_vehicles', 'format_convoy_table', 'run_convoy']


class ConvoyRecorder:
    """
    Record every vehicle's output topics (raw) and odometry, stamped with the sim clock.

    The node's :class:`~terrain_soil.ros.replay.OutputRecorder` for several vehicles, on
    a sim-time sidecar node of this process.

    Parameters
    ----------
    names : list of str
        The vehicles (``vehicles.names``).
    params : TerrainParams
        Their wheel names (every vehicle the same kind).

    """

    def __init__(self, names: list[str], params: TerrainParams) -> None:
        # The loopback DDS environment is set before these (rclpy) imports.
        from terrain_soil.ros.replay import OutputRecorder, SimTimeSidecar

        self._sidecar = SimTimeSidecar('terrain_soil_demo_convoy_recorder')
        self._outputs = OutputRecorder(
            self._sidecar.node, params, record_poses=True, vehicles=tuple(names)
        )
        #: Each vehicle's topics, every recorded topic and its type, the raw messages, and
        #: per vehicle ``(stamp [ns], x [m], y [m], forward speed [m/s])`` of its odometry.
        self.configs = self._outputs.configs
        self.topics = self._outputs.topics
        self.messages = self._outputs.messages
        self.odometry = self._outputs.odometry
        self._sidecar.start()

    def wait_for_node(self, topic: str, timeout_s: float) -> None:
        """Wait until the node publishes ``topic``; DemoError after ``timeout_s``."""
        if not self._sidecar.wait_for_publisher(topic, timeout_s):
            raise DemoError(
                f'the terrain node did not come up: nobody publishes {topic} after {timeout_s:g} s'
            )

    def write_bag(self, path: Path) -> Path:
        """Write every recorded message into one output bag (every vehicle's topics)."""
        return self._outputs.write_bag(path)

    def close(self) -> None:
        """Stop recording (idempotent)."""
        self._sidecar.close()


def _path_gaps_m(
    odometry: dict[str, list[tuple[int, float, float, float]]], starts_m: list[float]
) -> list[tuple[float, float]]:
    """
    Range of each follower's path distance behind the vehicle ahead, over the drive [m].

    The path driven is the integral of the odometry's forward speed (the point that
    follows the path), at the stamps all vehicles share (one clock).
    """
    names = list(odometry)
    common = set.intersection(*({t for t, *_ in odometry[n]} for n in names))
    stamps = np.array(sorted(common), dtype=np.int64)
    if len(stamps) < 2:
        return [(math.nan, math.nan)] * (len(names) - 1)
    s = []
    for name, start in zip(names, starts_m):
        speed = {t: v for t, _, _, v in odometry[name]}
        v = np.abs(np.array([speed[t] for t in stamps]))
        dt = np.diff(stamps) * 1e-9
        s.append(start + np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt))))
    return [
        (float(np.min(s[k - 1] - s[k])), float(np.max(s[k - 1] - s[k])))
        for k in range(1, len(names))
    ]


def convoy_vehicles(
    names: list[str],
    wheel_names: list[str],
    decoded: dict[str, tuple[list, list]],
    odometry: dict[str, list[tuple[int, float, float, float]]],
    *,
    rate_hz: float,
) -> tuple[dict[str, ResultLog], dict[str, dict[str, Any]]]:
    """
    Build each vehicle's log from its own snapshot and totals messages, and its numbers.

    Parameters
    ----------
    names : list of str
        The vehicles, leader first.
    wheel_names : list of str
        Every vehicle's wheels.
    decoded : dict
        Per vehicle ``(snapshots, totals)``: ``(receive time [ns], message)`` lists.
    odometry : dict
        Per vehicle ``(stamp [ns], x [m], y [m], speed [m/s])``, for the path.
    rate_hz : float
        The node's step rate [Hz].

    Returns
    -------
    (dict, dict)
        Per vehicle its :class:`ResultLog`, and the ``vehicles`` section of summary.json
        (:func:`~terrain_soil.report.fleet_log.vehicles_section`, as the evaluator's).

    """
    t0 = min(decoded[n][0][0][0] for n in names if decoded[n][0])
    logs, summaries = {}, {}
    for name in names:
        snapshots, totals = decoded[name]
        poses = sorted((t, x, y) for t, x, y, _ in odometry[name])
        log = log_from_output_messages(wheel_names, snapshots, totals, start_ns=t0, poses=poses)
        span_s = (snapshots[-1][0] - snapshots[0][0]) * 1e-9 if snapshots else 0.0
        logs[name] = log
        summaries[name] = summarize(log, duration_s=span_s, rate_hz=rate_hz)
    return logs, vehicles_section(summaries)


def _combined_log(
    names: list[str],
    wheel_names: list[str],
    decoded: dict[str, tuple[list, list]],
    poses: list[tuple[int, float, float]],
) -> ResultLog:
    """
    One log of every vehicle's wheels (``<vehicle>/<wheel>``), at the ticks all of them have.

    The vehicle row adds the powers and energies and keeps the least of the margins,
    turning speeds and turn radii; the pose is the leader's (the plots' path).
    """
    rows: dict[str, dict[float, tuple[int, np.ndarray, np.ndarray]]] = {}
    for name in names:
        rows[name] = {}
        for (t_ns, snap), (_, tot) in zip(*decoded[name]):
            model_time_s, table = decode_wheel_snapshot(snap, wheel_names)
            rows[name][model_time_s] = (t_ns, table, decode_vehicle_totals(tot)[1])
    common = sorted(set.intersection(*(set(r) for r in rows.values())))
    log = ResultLog([f'{n}/{w}' for n in names for w in wheel_names])
    summed = [VEHICLE_FIELDS.index(f) for f in ('total_power_w', 'total_energy_j')]
    fz = WHEEL_FIELDS.index('force_z_n')
    pose_t = np.array([p[0] for p in poses], dtype=np.int64)
    t0 = rows[names[0]][common[0]][0] if common else 0
    for model_time_s in common:
        parts = [rows[n][model_time_s] for n in names]
        t_ns = parts[0][0]
        table = np.concatenate([p[1] for p in parts])
        vehicles = np.array([p[2] for p in parts])
        vehicle = vehicles.min(axis=0)
        vehicle[summed] = vehicles[:, summed].sum(axis=0)
        k = int(np.searchsorted(pose_t, t_ns, side='right')) - 1
        pose = (poses[k][1], poses[k][2], 0.0) if k >= 0 else None
        stale = bool(np.all(table[:, fz] == 0.0))
        log.add_row((t_ns - t0) * 1e-9, model_time_s, table, vehicle, pose, stale)
    return log


def format_convoy_table(vehicles: dict[str, dict[str, Any]]) -> str:
    """Format the energy per vehicle: distance, energy, per metre, compaction and its share."""
    head = (
        f'{"vehicle":<10}{"distance m":>11}{"energy kJ":>11}{"J/m":>9}'
        f'{"compact kJ":>12}{"share %":>9}{"compact J/m":>13}'
    )
    lines = [head, '-' * len(head)]
    for name, v in vehicles.items():
        compaction = v['energy_by_mechanism_j']['compaction'] or 0.0
        lines.append(
            f'{name:<10}{v["distance_m"] or 0.0:>11.1f}{1e-3 * (v["energy_j"] or 0.0):>11.2f}'
            f'{v["energy_per_distance_j_m"] or 0.0:>9.0f}{1e-3 * compaction:>12.2f}'
            f'{100.0 * (v["compaction_share"] or 0.0):>9.1f}'
            f'{v["compaction_per_distance_j_m"] or 0.0:>13.0f}'
        )
    return '\n'.join(lines)


def _followers_line(vehicles: dict[str, dict[str, Any]]) -> str:
    """One line: each follower's compaction energy per metre against the leader's."""
    names = list(vehicles)
    lead = vehicles[names[0]]['compaction_per_distance_j_m'] or 0.0
    parts = []
    for name in names[1:]:
        own = vehicles[name]['compaction_per_distance_j_m'] or 0.0
        parts.append(f'{name} {own:.0f} J/m ({100.0 * (own / lead - 1.0):+.0f} %)' if lead else
                     f'{name} {own:.0f} J/m')
    return (
        f'compaction per metre in the ruts: {names[0]} {lead:.0f} J/m; ' + ', '.join(parts)
    )


def run_convoy(
    out_dir: Path,
    params_file: Path,
    count: int,
    *,
    gap_m: float = CONVOY_GAP_M,
    scenario: str = 'figure_eight',
    duration_s: float | None = None,
    real_time_factor: float = 1.0,
    timeout_s: float | None = None,
    vehicle: str | None = None,
    stream: Any = sys.stdout,
) -> dict[str, Any]:
    """
    Run the node with a convoy of ``count`` demo vehicles, record, and write the outputs.

    Parameters
    ----------
    out_dir : Path
        Output folder (created).
    params_file : Path
        Parameters of the node and of every vehicle (``vehicles.params_files: ['']``).
    count : int
        Number of vehicles (``lead``, ``v2``, ...).
    gap_m : float, default CONVOY_GAP_M
        Path distance between consecutive vehicles [m].
    scenario : str, default 'figure_eight'
        The leader's scenario (:func:`~terrain_soil.demo.convoy.convoy_plan`).
    duration_s : float, optional
        Cut the drive after this much simulated time [s].
    real_time_factor : float, default 1.0
        Simulated seconds per wall second [-].
    timeout_s : float, optional
        Wall-time limit of the drive [s].
    vehicle : str, optional
        Name of the demo vehicle kind, for the summary and the printout.
    stream : file, default sys.stdout
        Where the tables go.

    Returns
    -------
    dict
        The summary, with ``vehicles`` (per vehicle) and ``convoy`` (names, gap, the
        range of each follower's gap along the path).

    Raises
    ------
    DemoError
        When a process fails or the drive does not finish in time.
    ScenarioError
        For a convoy the scenario cannot carry.

    """
    params = load_demo_params(params_file)
    urdf = resolve_urdf_file(params_file)
    plan = get_scenario(scenario)
    members = convoy_plan(plan, count, gap_m=gap_m)
    names = [m.name for m in members]
    out_dir.mkdir(parents=True, exist_ok=True)
    domain = reserve_domain_id()
    set_loopback_env(domain)
    env = loopback_env(domain)
    node_cmd = [
        sys.executable, '-m', 'terrain_soil.ros.node', '--ros-args',
        '--params-file', str(params_file), '-p', 'use_sim_time:=true',
        '-p', f'vehicles.names:=[{",".join(names)}]',
    ]
    if urdf is not None:
        node_cmd += ['-p', f'vehicle.urdf_file:={urdf}']
    vehicle_cmd = [
        sys.executable, '-m', 'terrain_soil.demo.vehicle', '--scenario', plan.name,
        '--params', str(params_file), '--real-time-factor', str(real_time_factor),
        '--convoy', str(count), '--convoy-gap-m', str(gap_m),
    ]
    if duration_s is not None:
        vehicle_cmd += ['--duration-s', str(duration_s)]
    sim_s = duration_s if duration_s is not None else members[0].scenario.length_m / max(
        abs(leg.speed_m_s) for leg in plan.legs) + 10.0
    limit_s = timeout_s if timeout_s is not None else 3.0 * sim_s / real_time_factor + 60.0
    logs_dir = out_dir / 'logs'
    logs_dir.mkdir(exist_ok=True)
    node_proc = vehicle_proc = recorder = None
    first = load_topic_config().for_vehicle(names[0])
    try:
        with (
            open(logs_dir / 'node.log', 'wb') as node_log,
            open(logs_dir / 'vehicle.log', 'wb') as vehicle_log,
        ):
            node_proc = subprocess.Popen(
                node_cmd, env=env, stdout=node_log, stderr=subprocess.STDOUT
            )
            recorder = ConvoyRecorder(names, params)
            recorder.wait_for_node(first.wheel_snapshot.topic, 60.0)
            vehicle_proc = subprocess.Popen(
                vehicle_cmd, env=env, stdout=vehicle_log, stderr=subprocess.STDOUT
            )
            deadline = time.monotonic() + limit_s
            while vehicle_proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            code = vehicle_proc.returncode
            if code is None:
                raise DemoError(
                    f'the drive did not finish within {limit_s:.0f} s of wall time; '
                    f'see {logs_dir}'
                )
            if code != 0:
                raise DemoError(
                    f'the demo vehicle exited with {code}; see {logs_dir / "vehicle.log"}'
                )
            if node_proc.poll() is not None:
                raise DemoError(
                    f'the terrain node exited with {node_proc.returncode}; '
                    f'see {logs_dir / "node.log"}'
                )
            # The node's last outputs are still on their way.
            time.sleep(1.0)
            _stop(node_proc)
        recorder.close()
        bag_path = recorder.write_bag(out_dir / OUTPUT_BAG_NAME)
    finally:
        _stop(vehicle_proc)
        _stop(node_proc)
        if recorder is not None:
            recorder.close()
    return _write_convoy_outputs(
        out_dir, bag_path, recorder, members, params, title=plan.name,
        extra={
            'scenario': plan.name,
            **({'vehicle': vehicle} if vehicle else {}),
            'source': 'live: terrain_soil node with a convoy of terrain_soil_demo_vehicle',
        },
        stream=stream,
    )


def _write_convoy_outputs(
    out_dir: Path,
    bag_path: Path,
    recorder: ConvoyRecorder,
    members: list[Any],
    params: TerrainParams,
    *,
    title: str,
    extra: dict[str, Any],
    stream: Any,
) -> dict[str, Any]:
    """Decode what was recorded, build the logs and the summary, write and print them."""
    store = jazzy_typestore()
    names = [m.name for m in members]

    def decode(topic: str, msgtype: str) -> list[tuple[int, Any]]:
        return [(t, store.deserialize_cdr(raw, msgtype)) for t, raw in recorder.messages[topic]]

    decoded = {}
    for name, cfg in recorder.configs.items():
        snapshots = decode(cfg.wheel_snapshot.topic, cfg.wheel_snapshot.msg_type)
        if not snapshots:
            raise DemoError(
                f'the terrain node sent no snapshots of {name}; see {out_dir / "logs"}'
            )
        decoded[name] = (snapshots, decode(cfg.vehicle_totals.topic, cfg.vehicle_totals.msg_type))
    rate_hz = params['update_rate_hz']
    _, vehicles = convoy_vehicles(
        names, params.wheel_names, decoded, recorder.odometry, rate_hz=rate_hz
    )
    lead_poses = sorted((t, x, y) for t, x, y, _ in recorder.odometry[names[0]])
    log = _combined_log(names, params.wheel_names, decoded, lead_poses)
    snapshots = decoded[names[0]][0]
    span_s = (snapshots[-1][0] - snapshots[0][0]) * 1e-9
    gaps = _path_gaps_m(recorder.odometry, [m.path_start_m for m in members])
    distance_m = vehicles['total']['distance_m'] or 0.0
    summary = summarize(log, duration_s=span_s, rate_hz=rate_hz, extra={
        **extra,
        'notes': [
            'distance_m and energy_per_distance_j_m are over all vehicles (vehicle metres)',
            'input rejections are counted by the node (see its /diagnostics)',
        ],
        'convoy': {
            'vehicles': names,
            'gap_m': -members[1].path_start_m,
            'gap_range_m': {n: [round(lo, 3), round(hi, 3)] for n, (lo, hi) in
                            zip(names[1:], gaps)},
        },
        'vehicles': vehicles,
    })
    summary['distance_m'] = round(distance_m, 4)
    summary['energy_per_distance_j_m'] = (
        round(summary['energy_j'] / distance_m, 4) if distance_m else None
    )
    soil_map = load_topic_config().soil_map
    resolution = params['grid.resolution_m']
    columns = _rut_columns(decode(soil_map.topic, soil_map.msg_type), resolution)
    files = [bag_path] + write_outputs(
        out_dir, log, summary, None, title=title, rut_columns=columns, resolution_m=resolution
    )
    gap_text = ', '.join(f'{n} {lo:.1f}-{hi:.1f} m' for n, (lo, hi) in zip(names[1:], gaps))
    print(f'convoy of {len(names)} ({", ".join(names)}) {-members[1].path_start_m:g} m apart, '
          f'scenario {title}', file=stream)
    print(
        f'{summary["steps"]} node ticks over {span_s:.2f} s of simulated time, '
        f'{distance_m:.1f} vehicle metres, {1e-3 * summary["energy_j"]:.2f} kJ into the soil; '
        f'gaps along the path: {gap_text}',
        file=stream,
    )
    print(format_wheel_table(summary), file=stream)
    print(format_convoy_table(vehicles['per_vehicle']), file=stream)
    print(_followers_line(vehicles['per_vehicle']), file=stream)
    print(f'wrote {", ".join(p.name for p in files)} to {out_dir}', file=stream)
    return summary
