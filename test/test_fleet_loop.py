"""
The loop core with several vehicles (``vehicles.names``): one soil, own inputs and outputs.

Issue 13 §1: the vehicles of ``vehicles.names`` take their ``vehicle.*`` values from
``vehicles.params_files``, each has its own inputs and outputs, and all step one
soil in the same update; a vehicle without fresh inputs rests (zero forces) while
the others step; the fleet's soil and vehicles save and load together.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scripted_stryker import CircleDrive, joint_state_msg, odometry_msg
from terrain_soil.bag.typestore import jazzy_typestore, message_types
from terrain_soil.bridge.lanes import wheels_of_lane
from terrain_soil.bridge.loop import LoopCore, TickStatus, wrench_wheels
from terrain_soil.bridge.topics import load_topic_config
from terrain_soil.core.fleet_params import fleet_vehicles
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.core.soil_state import SoilStateError

ROOT = Path(__file__).resolve().parents[1]
VALUES = {'grid.resolution_m': 0.1, 'wrench_rate_hz': 25.0}
PERIOD_NS = 10_000_000
START_NS = 100 * 10**9
TYPES = message_types(jazzy_typestore())


def _params(**extra: object) -> TerrainParams:
    return TerrainParams.from_mapping({**VALUES, **extra})


def _core(params: TerrainParams) -> LoopCore:
    return LoopCore(params, load_topic_config(), TYPES)


def _feed(core: LoopCore, vehicle: str, drive: CircleDrive, t_s: float, now_ns: int) -> None:
    params = core.tracker_of(vehicle).params
    stamp_s = now_ns * 1e-9
    pose = drive.pose(t_s)
    core.take_joint_state(
        joint_state_msg(params, drive.spin_rad_s(params), stamp_s), stamp_s, now_ns, vehicle
    )
    core.take_odometry(
        odometry_msg(pose, (drive.speed_m_s, 0.0, drive.yaw_rate_rad_s), stamp_s),
        stamp_s,
        now_ns,
        vehicle,
    )


def test_names_and_files_make_the_vehicles(tmp_path: Path) -> None:
    m113 = ROOT / 'config' / 'm113_cl.yaml'
    vehicles = fleet_vehicles(
        _params(**{'vehicles.names': ['lead', 'm113'], 'vehicles.params_files': ['', str(m113)]})
    )
    assert list(vehicles) == ['lead', 'm113']
    assert vehicles['lead']['vehicle.kind'] == 'wheeled'
    assert vehicles['m113']['vehicle.kind'] == 'tracked'
    # Only the vehicle section of a file is taken.
    assert all(k.startswith('vehicle.') for k in vehicles['m113'])
    assert fleet_vehicles(_params()) is None


@pytest.mark.parametrize(
    'names, files, words',
    [
        (['lead', 'lead'], [''], 'lead given more than once'),
        (['lead', '2nd'], [''], "'2nd' is not a vehicle name"),
        (['a/b'], [''], "'a/b' is not a vehicle name"),
        (['a', 'b', 'c'], ['', ''], 'has 2 entries for 3 vehicles'),
        (['a'], ['/nonexistent/v.yaml'], "vehicle 'a' (vehicles.params_files)"),
    ],
)
def test_bad_fleet_parameters_are_refused_in_one_line(
    names: list[str], files: list[str], words: str
) -> None:
    with pytest.raises(ParamError) as err:
        _core(_params(**{'vehicles.names': names, 'vehicles.params_files': files}))
    assert words in str(err.value) and '\n' not in str(err.value)


def test_each_vehicle_has_its_own_topics_and_frames() -> None:
    core = _core(_params(**{'vehicles.names': ['lead', 'follower']}))
    assert core.vehicle_names == ['lead', 'follower']
    lead, follower = core.lanes
    assert lead.topics.joint_states.topic == '/lead/joint_states'
    assert follower.topics.odometry.topic == '/follower/odom'
    assert follower.topics.vehicle_totals.topic == '/terrain_soil/follower/vehicle'
    assert follower.topics.wheel_wrench.name(wheel='wheel_1l') == (
        '/terrain_soil/follower/wheels/wheel_1l/wrench'
    )
    assert follower.topics.diagnostics.topic == '/diagnostics'
    assert follower.wheel_frames[0] == 'follower/wheel_1l'
    assert (lead.offset, follower.offset) == (0, 8)
    # One grid for all.
    assert lead.model.grid is follower.model.grid


def test_one_unnamed_vehicle_is_unchanged() -> None:
    core = _core(_params())
    assert core.fleet is None and core.vehicle_names == ['']
    assert core.lanes[0].topics.joint_states.topic == '/joint_states'
    assert core.soil_model is core.model


def _drive_two(core: LoopCore, ticks: int, *, follower_from: int = 0) -> list:
    drive = CircleDrive(speed_m_s=3.0, radius_m=12.0)
    out = []
    for k in range(ticks):
        now_ns = START_NS + k * PERIOD_NS
        t_s = k * PERIOD_NS * 1e-9
        _feed(core, 'lead', drive, t_s, now_ns)
        if k >= follower_from:
            # Two seconds (6 m) behind on the same circle: in the leader's ruts.
            _feed(core, 'follower', drive, t_s - 2.0, now_ns)
        out.append(core.tick(now_ns))
    return out


def test_a_follower_rolls_in_the_leaders_ruts_through_the_loop() -> None:
    core = _core(_params(**{'vehicles.names': ['lead', 'follower']}))
    ticks = _drive_two(core, 500)
    last = ticks[-1]
    assert last.status is TickStatus.STEPPED
    assert [lane.name for lane in last.lanes] == ['lead', 'follower']
    assert all(lane.status is TickStatus.STEPPED for lane in last.lanes)
    # Tick.result is the first vehicle's.
    assert last.result is last.lanes[0].result
    compaction = [
        sum(t.lanes[i].result.power_compaction_w.sum() for t in ticks[300:]) for i in (0, 1)
    ]
    assert compaction[1] < 0.8 * compaction[0]


def test_a_vehicle_without_inputs_rests_while_the_others_step() -> None:
    core = _core(_params(**{'vehicles.names': ['lead', 'follower']}))
    ticks = _drive_two(core, 100, follower_from=10**9)
    last = ticks[-1]
    assert last.status is TickStatus.STEPPED
    lead, follower = last.lanes
    assert lead.status is TickStatus.STEPPED and follower.status is TickStatus.STALE
    assert np.all(follower.result.force_x_n == 0.0)
    # Its clock keeps up with the soil's.
    assert follower.result.time_s == pytest.approx(lead.result.time_s)
    models = core.fleet.models
    assert models['lead'].time_s == models['follower'].time_s


def test_nothing_steps_when_every_vehicle_is_stale() -> None:
    core = _core(_params(**{'vehicles.names': ['lead', 'follower']}))
    tick = core.tick(START_NS)
    assert tick.status is TickStatus.STALE
    assert all(lane.status is TickStatus.STALE for lane in tick.lanes)
    assert core.fleet.time_s == 0.0


def test_wrenches_are_staggered_over_all_vehicles_wheels() -> None:
    every = 5
    seen: list[int] = []
    for index in range(every):
        wheels = wrench_wheels(index, 16, every)
        for offset in (0, 8):
            own = wheels_of_lane(wheels, offset, 8)
            assert all(0 <= i < 8 for i in own)
            seen += [offset + i for i in own]
    assert sorted(seen) == list(range(16))


def test_live_soil_changes_apply_to_every_vehicle_and_vehicle_changes_are_refused() -> None:
    core = _core(_params(**{'vehicles.names': ['lead', 'follower']}))
    core.set_parameters({'soil.saturation_pct': 80.0})
    assert core.tick(START_NS).notice is None
    assert all(m.params['soil.saturation_pct'] == 80.0 for m in core.fleet.models.values())
    core.set_parameters({'vehicle.max_speed_m_s': 10.0})
    notice = core.tick(START_NS + PERIOD_NS).notice
    assert 'vehicle.max_speed_m_s cannot change on a fleet' in notice


def test_a_fleet_saves_and_loads_its_soil_and_vehicles(tmp_path: Path) -> None:
    params = _params(**{'vehicles.names': ['lead', 'follower']})
    core = _core(params)
    _drive_two(core, 200)
    fleet = core.fleet
    path = tmp_path / 'fleet.npz'
    fleet.save_state(path)
    energies = {n: m.model_part()['energy_j'] for n, m in fleet.models.items()}
    other = _core(params).fleet
    assert other.load_state(path) is True
    for n, m in other.models.items():
        np.testing.assert_array_equal(m.model_part()['energy_j'], energies[n])
        assert m.grid is other.grid
    assert other.time_s == fleet.time_s
    # A file of other vehicles is refused, naming them; nothing changes.
    lone = _core(_params()).model
    with pytest.raises(SoilStateError, match='lead/wheel_1l'):
        lone.load_state(path)
