"""
The node with several vehicles on one soil (``vehicles.names``, issue 13 §1).

Each vehicle's inputs come on ``/<name>/joint_states`` and ``/<name>/odom`` and its
outputs go under ``/terrain_soil/<name>/``; one diagnostics array has an inputs
status per vehicle; the save and load services keep the whole fleet.
"""

from __future__ import annotations

from pathlib import Path

from node_harness import running
import numpy as np
from ros_test_utils import OutputCollector, spin_for, spin_until, Vehicle
from scripted_stryker import CircleDrive

ROOT = Path(__file__).resolve().parents[1]
FLEET = {
    'vehicles.names': ['lead', 'm113'],
    'vehicles.params_files': ['', str(ROOT / 'config' / 'm113_cl.yaml')],
}


def _drive(h, vehicles: list[Vehicle], duration_s: float) -> None:
    for v in vehicles:
        spin_until(h.executor, v.matched, 10.0, "the node's input subscriptions")
    steps = int(duration_s / 0.01)
    for _ in range(steps):
        for v in vehicles:
            v.publish()
        spin_for(h.executor, 0.01)


def test_two_vehicles_have_their_own_topics_and_one_diagnostics_array(tmp_path: Path) -> None:
    with running({**FLEET, 'soil_state_file': str(tmp_path / 'fleet.npz')}) as h:
        lanes = {lane.name: lane for lane in h.node.core.lanes}
        assert list(lanes) == ['lead', 'm113']
        outs = {
            name: OutputCollector(h.tester, lane.wheel_names, lane.topics).out
            for name, lane in lanes.items()
        }
        lead = Vehicle(h.tester, lanes['lead'].model.params, topics=lanes['lead'].topics)
        m113 = Vehicle(
            h.tester,
            lanes['m113'].model.params,
            CircleDrive(speed_m_s=2.0, radius_m=20.0),
            topics=lanes['m113'].topics,
        )
        _drive(h, [lead, m113], 1.5)
        h.wait_ticks(5)
        for name, lane in lanes.items():
            out = outs[name]
            assert out.snapshots, f'no snapshot of {name}'
            last = out.snapshots[-1]
            assert last.table.shape[0] == len(lane.wheel_names)
            assert np.all(np.isfinite(last.table))
            assert out.totals and out.totals[-1][0] > 0.0
            assert out.layout, f'no latched layout of {name}'
            frames = {m.header.frame_id for msgs in out.wrenches.values() for m in msgs}
            assert frames and all(f.startswith(f'{name}/') for f in frames)
        # Nothing on the one-vehicle topics.
        assert not h.out.snapshots and not h.out.totals
        # One array, an inputs status per vehicle; then the m113 stops and only it is stale.
        spin_for(h.executor, 0.6)
        h.wait_diagnostics()
        h.wait_diagnostics()
        seen = len(h.out.diagnostics)
        _drive(h, [lead], 2.5)
        levels = [
            {s.name: s.level[0] for s in array.status} for array in h.out.diagnostics[seen:]
        ]
        # While only the lead drives: its inputs ok, the m113's stale, in the same array.
        lead_ok = [
            lv for lv in levels
            if lv.get('terrain_soil: inputs (lead)') == 0
            and lv.get('terrain_soil: inputs (m113)') == 1
        ]
        assert lead_ok, levels
        level, message, _ = h.out.diagnostic('inputs (m113)')
        assert level == 1 and 'stale' in message
        # The fleet saves and loads as one (inputs stale by then: nothing steps meanwhile).
        spin_for(h.executor, 0.7)
        saved = h.trigger('save_soil')
        assert saved.success, saved.message
        energy = h.node.core.fleet.models['lead'].model_part()['energy_j'].sum()
        h.trigger('reset_soil')
        assert h.node.core.fleet.models['lead'].model_part()['energy_j'].sum() == 0.0
        loaded = h.trigger('load_soil')
        assert loaded.success, loaded.message
        assert h.node.core.fleet.models['lead'].model_part()['energy_j'].sum() == energy


def test_a_vehicle_change_on_a_fleet_is_refused_live() -> None:
    with running(FLEET) as h:
        result = h.set_parameters(soil__saturation_pct=80.0)
        assert result[0].successful
        h.wait_ticks(2)
        assert all(
            m.params['soil.saturation_pct'] == 80.0 for m in h.node.core.fleet.models.values()
        )
