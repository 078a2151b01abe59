"""
The ``terrain-soil-eval BAG --params YAML --out DIR`` command: options, refusals, report.

See :func:`terrain_soil.bag.evaluate.evaluate_bag` for what it writes. A bag or option
that cannot be evaluated is refused with one line on stderr that says what the bag
does contain, and exit code 2 (:data:`~terrain_soil.bag.errors.EXIT_REFUSED`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
import sys

from terrain_soil.bag.errors import BagEvalError, EXIT_REFUSED
from terrain_soil.bag.evaluate import evaluate_bag
from terrain_soil.bridge.loop import CLOCK_RESET_POLICIES
from terrain_soil.core.fleet_params import fleet_names
from terrain_soil.core.params import (
    load_params_file,
    ParamError,
    TerrainParams,
    yaml_overrides,
)

#: Exit code after SIGINT (Ctrl-C), as a shell reports it: 128 + 2.
EXIT_INTERRUPTED = 130

__all__ = ['build_parser', 'main']


def build_parser() -> argparse.ArgumentParser:
    """Build the ``terrain-soil-eval`` argument parser."""
    p = argparse.ArgumentParser(
        prog='terrain-soil-eval',
        description='Evaluate a recorded drive (rosbag2, MCAP or sqlite3) with the terrain model '
        'and write an output bag, wheels.csv, summary.json and plots.',
    )
    p.add_argument('bag', type=Path, help='rosbag2 folder (with metadata.yaml)')
    p.add_argument('--params', type=Path, required=True, help='ROS 2 parameters file (YAML)')
    p.add_argument(
        '--urdf',
        type=Path,
        default=None,
        help="the vehicle's URDF (sets vehicle.urdf_file): wheels, joints, tire size and mass "
        'from it, values set in --params over them (one vehicle only: a fleet of '
        'vehicles.names takes each URDF from its params file)',
    )
    p.add_argument(
        '--out',
        required=True,
        help='output folder: new, empty, or a previous result of this tool (with --force)',
    )
    p.add_argument(
        '--force', action='store_true', help='replace a previous result of this tool in --out'
    )
    p.add_argument(
        '--rate-hz',
        type=float,
        default=None,
        help="model step rate in bag time [Hz] (default: the parameters' update_rate_hz)",
    )
    p.add_argument(
        '--joint-topic', default=None, help='sensor_msgs/msg/JointState topic (one vehicle only)'
    )
    p.add_argument(
        '--odom-topic', default=None, help='nav_msgs/msg/Odometry topic (one vehicle only)'
    )
    p.add_argument(
        '--pose-topic',
        default=None,
        help='geometry_msgs/msg/PoseStamped topic that overrides the odometry pose (e.g. UTM)',
    )
    p.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    p.add_argument(
        '--assume-rolling',
        action='store_true',
        help='no joint states needed: derive each wheel spin from the odometry twist as '
        'rolling without slip (longitudinal slip and its shear are then not measured; '
        'distance from the twist)',
    )
    p.add_argument(
        '--on-clock-reset',
        choices=CLOCK_RESET_POLICIES,
        default='reset',
        help='when input stamps jump back (a simulator reset): reset the soil and energies '
        '(default), or keep them and take the jump as a new time origin of the inputs',
    )
    return p


def _urdf_notes(params_file: Path, params: TerrainParams, overridden: list[str]) -> None:
    """Say once where the vehicle came from and which URDF values the parameters file replaced."""
    urdf = params['vehicle.urdf_file']
    if not urdf:
        return
    print(
        f'note: vehicle from {urdf}: {len(params.wheel_names)} wheels '
        f'({", ".join(params.wheel_names)})',
        file=sys.stderr,
    )
    if overridden:
        print(
            f"note: {params_file} replaces the URDF's {', '.join(overridden)}", file=sys.stderr
        )


def _refuse_urdf_with_fleet(params_file: Path) -> None:
    """Refuse ``--urdf`` (one vehicle) for a parameters file that names several vehicles."""
    names = fleet_names(TerrainParams(load_params_file(params_file)[0]))
    if names:
        raise BagEvalError(
            f'--urdf gives one vehicle, but vehicles.names in {params_file} gives '
            f'{len(names)} ({", ".join(names)}); set vehicle.urdf_file in the params file of '
            'each vehicle (vehicles.params_files) instead'
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``terrain-soil-eval``; 0 on success, 2 for a bag or option it refuses, 130 on SIGINT."""
    args = build_parser().parse_args(argv)
    try:
        urdf = {} if args.urdf is None else {'vehicle.urdf_file': str(args.urdf)}
        if urdf:
            _refuse_urdf_with_fleet(args.params)
        values, overridden = load_params_file(args.params, overrides=urdf)
        params = TerrainParams(values)
        _urdf_notes(args.params, params, overridden)
        if not yaml_overrides(args.params) and not urdf:
            print(
                f'note: {args.params} sets no parameters: using the schema defaults '
                '(the Stryker on CL soil)',
                file=sys.stderr,
            )
        result = evaluate_bag(
            args.bag,
            params,
            args.out,
            rate_hz=args.rate_hz,
            joint_topic=args.joint_topic,
            odom_topic=args.odom_topic,
            pose_topic=args.pose_topic,
            progress=sys.stderr,
            plots=not args.no_plots,
            force=args.force,
            on_clock_reset=args.on_clock_reset,
            assume_rolling=args.assume_rolling,
            # Without --urdf, a /robot_description recorded in the bag gives the vehicle.
            params_given=yaml_overrides(args.params) if not urdf else None,
        )
    except (BagEvalError, ParamError) as err:
        print(f'terrain-soil-eval: error: {err}', file=sys.stderr)
        return EXIT_REFUSED
    except KeyboardInterrupt:
        print('terrain-soil-eval: interrupted; no new outputs written', file=sys.stderr)
        return EXIT_INTERRUPTED
    for note in result.summary['notes']:
        print(f'note: {note}', file=sys.stderr)
    s = result.summary
    print(
        f'{s["steps"]} steps at {s["rate_hz"]:g} Hz over {s["duration_s"]:.2f} s of bag time, '
        f'{s["distance_m"]:.2f} m driven, {1e-3 * s["energy_j"]:.2f} kJ into the soil, '
        f'max sinkage {1e3 * s["max_sinkage_m"]:.1f} mm'
    )
    for name, v in s.get('vehicles', {}).get('per_vehicle', {}).items():
        print(
            f'  {name}: {(v["distance_m"] or 0.0):.2f} m driven, '
            f'{1e-3 * (v["energy_j"] or 0.0):.2f} kJ into the soil'
        )
    print(
        f'speed: {result.ms_per_step:.2f} ms per step (reading + stepping + writing), '
        f'real-time factor {result.real_time_factor:.2f}x'
    )
    print(f'wrote {", ".join(p.name for p in result.files)} to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
