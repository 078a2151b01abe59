"""Copy-on-write snapshots: a save takes the moment it began while the model steps on."""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np
import pytest
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.soil_state import read_soil_state, write_soil_state

from test_model import drive_straight, single_wheel_params


def _drive(model: TerrainModel, seconds: float, **kwargs: Any) -> None:
    drive_straight(model, seconds=seconds, **kwargs)


def _moment(model: TerrainModel) -> dict[str, Any]:
    """Copy what a snapshot of this moment must hold, the plain way."""
    grid = model.grid
    n = grid.n_tiles
    return {
        'n': n,
        'keys': grid.tile_keys_array().copy(),
        'state': grid.state[:n].copy(),
        'layout': grid.layout,
        'time_s': model.time_s,
        'energy': model.zero_result().energy_by_mechanism_j.copy(),
    }


def _assert_is_the_moment(state, moment: dict[str, Any]) -> None:
    np.testing.assert_array_equal(state.tile_keys, moment['keys'])
    fields = (
        state.density_kg_m3,
        state.plastic_density_kg_m3,
        state.max_stress_pa,
        state.last_update_s,
    )
    for k, field in enumerate(fields):
        # The state holds every (layer, column): a coarse cell's element in each of its columns.
        np.testing.assert_array_equal(field, moment['layout'].to_columns(moment['state'][..., k]))
    assert state.time_s == moment['time_s']
    np.testing.assert_array_equal(state.energy_j, moment['energy'])


@pytest.fixture
def model() -> TerrainModel:
    """Build a tire model with ruts."""
    m = TerrainModel(single_wheel_params())
    _drive(m, seconds=0.4, yaw_rate_rad_s=0.2)
    return m


def test_a_snapshot_is_the_moment_it_began_while_the_model_steps_on(model):
    moment = _moment(model)
    pending = model.begin_snapshot()
    # Steps write tiles of the snapshot (the ruts under the tire) and allocate new ones.
    _drive(model, seconds=0.3, start=(0.2, 0.0))
    _drive(model, seconds=0.2, start=(8.0, 0.0))
    assert model.grid.n_tiles > moment['n']
    assert not np.array_equal(model.grid.state[: moment['n']], moment['state'])
    _assert_is_the_moment(pending.collect(), moment)
    # Collected: the grid copies nothing more.
    assert not model.grid._snapshots


@pytest.mark.parametrize('change', ['reset', 'idle', 'load'])
def test_a_reset_idle_or_load_during_a_snapshot_keeps_the_moment(model, change, tmp_path):
    other = TerrainModel(single_wheel_params())
    _drive(other, seconds=0.2, start=(7.0, 3.0))
    other.save_state(tmp_path / 'other.npz')
    moment = _moment(model)
    pending = model.begin_snapshot()
    if change == 'reset':
        model.reset()
    elif change == 'idle':
        model.idle(3600.0)
    else:
        model.load_state(tmp_path / 'other.npz')
    _assert_is_the_moment(pending.collect(), moment)


class _CountingLock:
    """A lock that counts how often it is taken."""

    def __init__(self) -> None:
        self.entered = 0

    def __enter__(self) -> None:
        self.entered += 1

    def __exit__(self, *exc: Any) -> None:
        return None


def test_collect_takes_the_lock_once_per_chunk(model):
    n = model.grid.n_tiles
    assert n >= 3
    lock = _CountingLock()
    model.begin_snapshot().collect(lock, chunk_tiles=1)
    # One chunk per tile, and once more to let the grid forget the snapshot.
    assert lock.entered == n + 1


def test_a_saved_snapshot_loads_and_goes_on_bit_for_bit(model, tmp_path):
    path = tmp_path / 'soil.npz'
    write_soil_state(model.begin_snapshot().collect(contextlib.nullcontext()), path)
    loaded = TerrainModel(single_wheel_params())
    assert loaded.load_state(path) is True
    states: list = []
    drive_straight(
        TerrainModel(single_wheel_params()), seconds=0.1, start=(0.3, 0.0), wheel_states=states
    )
    # The same steps from the saved moment: the same outputs and soil, bit for bit.
    for wheels in states:
        a, b = model.step(0.005, wheels), loaded.step(0.005, wheels)
        np.testing.assert_array_equal(a.wheel_table(), b.wheel_table())
    n = model.grid.n_tiles
    assert loaded.grid.n_tiles == n
    np.testing.assert_array_equal(loaded.grid.state[:n], model.grid.state[:n])


def test_prepare_state_leaves_the_model_until_the_swap(model, tmp_path):
    other = TerrainModel(single_wheel_params())
    _drive(other, seconds=0.2, start=(7.0, 3.0))
    path = tmp_path / 'other.npz'
    other.save_state(path)
    grid, before = model.grid, model.grid.state[: model.grid.n_tiles].tobytes()
    prepared = model.prepare_state(read_soil_state(path))
    assert model.grid is grid
    assert model.grid.state[: grid.n_tiles].tobytes() == before
    assert model.swap_state(prepared) is True
    assert model.grid is prepared.grid
    assert model.time_s == other.time_s
    n = other.grid.n_tiles
    np.testing.assert_array_equal(model.grid.state[:n], other.grid.state[:n])
