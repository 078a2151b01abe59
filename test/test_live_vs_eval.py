"""
The same result live.

A bag replayed with /clock into the running node gives the evaluator's results.

The node runs as a subprocess with ``use_sim_time`` and the loopback DDS environment;
``python -m terrain_soil.ros.replay`` publishes the bag's JointState, Odometry and /clock and
records the node's outputs. Stated tolerance: final energy per wheel within 2 %, final
sinkage per wheel and vehicle energy within 1 % (measured: below 0.1 % at half real time).
The node steps on its timer, which may fire a tick late under load, and may take an
input one tick later than the evaluator; both change the integration slightly, not the
physics, so the replay runs at half real time to leave the node headroom.
"""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

from numpy.testing import assert_allclose
from terrain_soil.bag.evaluate import evaluate_bag
from terrain_soil.bag.reader import read_output_bag
from terrain_soil.bag.writer import write_input_bag
from terrain_soil.core.params import TerrainParams
from terrain_soil.demo.scenarios import get_scenario, run_scenario
from terrain_soil.report.log import log_from_output_messages
from terrain_soil.report.summary import summarize
from terrain_soil.ros.env import loopback_env, reserve_domain_id

BIN = Path(sys.executable).parent
ENERGY_RTOL = 0.02
SINKAGE_RTOL = 0.01
VEHICLE_ENERGY_RTOL = 0.01


def _summary_of_output_bag(path: Path, params: TerrainParams) -> dict:
    messages = read_output_bag(path)
    log = log_from_output_messages(
        params.wheel_names,
        messages['/terrain_soil/wheels/snapshot'],
        messages['/terrain_soil/vehicle'],
    )
    return summarize(log, duration_s=0.0, rate_hz=params['update_rate_hz'])


def test_node_replay_matches_evaluator(
    tmp_path: Path, coarse_params_file: Path, coarse_params: TerrainParams
) -> None:
    params_file, params = coarse_params_file, coarse_params
    bag = write_input_bag(
        tmp_path / 'in',
        run_scenario(
            get_scenario('short_turn'),
            params,
            rate_hz=50.0,
            duration_s=4.0,
            start_pose=(3.0, -2.0, 0.5),
        ),
        params,
    )
    offline = evaluate_bag(bag, params, tmp_path / 'eval', plots=False).summary

    # This process's own domain (held by a lock file while the process lives).
    env = loopback_env(reserve_domain_id())
    with open(tmp_path / 'node.log', 'wb') as node_log:
        node = subprocess.Popen(
            [
                str(BIN / 'terrain_soil_node'),
                '--ros-args',
                '--params-file',
                str(params_file),
                '-p',
                'use_sim_time:=true',
            ],
            env=env,
            stdout=node_log,
            stderr=subprocess.STDOUT,
        )
        try:
            replay = subprocess.run(
                [
                    sys.executable,
                    '-m',
                    'terrain_soil.ros.replay',
                    str(bag),
                    '--params',
                    str(params_file),
                    '--record',
                    str(tmp_path / 'live'),
                    '--rate-factor',
                    '0.5',
                ],
                env=env,
                capture_output=True,
                text=True,
                timeout=120,
            )
        finally:
            node.terminate()
            try:
                node.wait(timeout=15)
            except subprocess.TimeoutExpired:
                node.kill()
                node.wait(timeout=15)
    assert replay.returncode == 0, replay.stderr + (tmp_path / 'node.log').read_text()
    live = _summary_of_output_bag(tmp_path / 'live', params)
    worst = max(
        abs(live['per_wheel'][w]['energy_j'] / offline['per_wheel'][w]['energy_j'] - 1.0)
        for w in params.wheel_names
    )
    print(
        f'live {live["steps"]} ticks vs offline {offline["steps"]} steps; worst wheel energy '
        f'deviation {100 * worst:.2f} %, vehicle '
        f'{100 * (live["energy_j"] / offline["energy_j"] - 1):.2f} %'
    )
    assert live['steps'] >= 0.8 * offline['steps']
    assert offline['energy_j'] > 0.0
    for wheel in params.wheel_names:
        assert_allclose(
            live['per_wheel'][wheel]['energy_j'],
            offline['per_wheel'][wheel]['energy_j'],
            rtol=ENERGY_RTOL,
            err_msg=wheel,
        )
        assert_allclose(
            live['per_wheel'][wheel]['final_sinkage_m'],
            offline['per_wheel'][wheel]['final_sinkage_m'],
            rtol=SINKAGE_RTOL,
            err_msg=wheel,
        )
    assert_allclose(live['energy_j'], offline['energy_j'], rtol=VEHICLE_ENERGY_RTOL)
