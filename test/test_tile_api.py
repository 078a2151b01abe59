"""Tiles out of the grid's pool and back: exact, slots reused, snapshots kept whole."""

from __future__ import annotations

import numpy as np
import pytest
from terrain_soil.core.model import TerrainModel
from test_grid_layout import circle, DT_S, stryker, two_code_map


def drive(model: TerrainModel, steps: int) -> list[bytes]:
    """Step along the circle; the bytes of every step's wheel table and vehicle row."""
    out = []
    for _ in range(steps):
        result = model.step(DT_S, circle(model, model.time_s))
        out.append(result.wheel_table().tobytes() + result.vehicle_row().tobytes())
    return out


def tiles_by_key(grid) -> dict:
    return {key: grid.export_tile(key) for key in grid.allocated_keys()}


def assert_same_tiles(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for key in a:
        assert sorted(a[key]) == sorted(b[key])
        for name in a[key]:
            assert a[key][name].dtype == b[key][name].dtype
            assert a[key][name].tobytes() == b[key][name].tobytes(), (key, name)


def test_export_release_restore_is_bit_exact_and_reuses_the_slot(tmp_path):
    model = TerrainModel({'soil.map_file': two_code_map(tmp_path), 'grid.resident_radius_m': 0.0})
    drive(model, 120)
    grid = model.grid
    keys = grid.allocated_keys()
    key = keys[len(keys) // 2]
    slot = grid._slots[key]
    arrays = grid.export_tile(key)
    assert sorted(arrays) == ['code_index', 'state']
    assert arrays['state'].shape == (grid.elements_per_tile, 4)
    assert (arrays['state'][:, 0] > grid.initial_density_kg_m3).any()
    n, capacity, generation = grid.n_tiles, grid.state.shape[0], grid.generation
    grid.release_tile(key)
    assert grid.n_tiles == n - 1 and key not in grid.allocated_keys()
    assert grid.generation == generation + 1
    assert len(grid.columns()['x_m']) == (n - 1) * grid.cells_per_tile
    with pytest.raises(KeyError, match='not allocated'):
        grid.export_tile(key)
    assert grid.restore_tile(key, arrays) == slot
    assert grid.n_tiles == n and grid.state.shape[0] == capacity
    again = grid.export_tile(key)
    for name in arrays:
        assert again[name].tobytes() == arrays[name].tobytes()
    assert grid.allocated_keys() == keys


def test_an_empty_like_grid_reads_exported_tiles_as_the_grid_does(tmp_path):
    model = TerrainModel({'soil.map_file': two_code_map(tmp_path), 'grid.resident_radius_m': 0.0})
    drive(model, 120)
    grid = model.grid
    scratch = grid.empty_like()
    assert scratch.n_tiles == 0 and scratch.residency is None
    assert np.array_equal(scratch.layer_level, grid.layer_level)
    for key in grid.allocated_keys():
        scratch.restore_tile(key, grid.export_tile(key))
    relaxed = {'now_s': model.time_s + 5.0, 'time_constant_s': model.relaxation_time_s}
    ours, theirs = grid.columns(**relaxed), scratch.columns(**relaxed)
    # The same slots in the same order, so the same columns bit for bit (two soils' densities).
    assert scratch.allocated_keys() == grid.allocated_keys()
    for name in ours:
        assert ours[name].tobytes() == theirs[name].tobytes(), name
    assert (ours['rut_depth_m'] > 0.0).any()


def test_a_new_tile_takes_a_freed_slot_and_is_undisturbed():
    model = stryker()
    drive(model, 60)
    grid = model.grid
    key = grid.allocated_keys()[0]
    slot, capacity, n = grid._slots[key], grid.state.shape[0], grid.n_tiles
    grid.release_tile(key)
    assert grid.tile_slot(10**6, -(10**6)) == slot
    assert grid.state.shape[0] == capacity and grid.n_tiles == n
    fresh = stryker().grid
    fresh.tile_slot(10**6, -(10**6))
    assert grid.export_tile((10**6, -(10**6)))['state'].tobytes() == fresh.state[0].tobytes()


def test_a_drive_over_released_and_restored_tiles_is_byte_identical():
    """Tiles out mid-drive, back in another order (other slots): the same drive bit for bit."""
    plain, spilled = stryker(), stryker()
    assert drive(plain, 150) == drive(spilled, 150)
    grid = spilled.grid
    out = tiles_by_key(grid)
    for key in out:
        grid.release_tile(key)
    assert grid.n_tiles == 0
    # Half of them back at once, in reverse order; the rest as the wheels reach them.
    keys = list(out)[::-1]
    for key in keys[: len(keys) // 2]:
        grid.restore_tile(key, out[key])
    grid.on_missing_tile = out.get
    assert drive(plain, 300) == drive(spilled, 300)
    assert_same_tiles(tiles_by_key(plain.grid), tiles_by_key(grid))
    assert grid.state.shape[0] == plain.grid.state.shape[0]
    tau = plain.params['soil.time_constant_s']
    a = plain.grid.snapshot(plain.time_s, tau)
    b = grid.snapshot(spilled.time_s, tau)
    order_a = {tuple(k): i for i, k in enumerate(a.tile_keys.tolist())}
    order_b = [order_a[tuple(k)] for k in b.tile_keys.tolist()]
    assert (a.density_kg_m3[order_b] == b.density_kg_m3).all()


def test_relax_save_and_load_see_the_resident_tiles_only(tmp_path):
    model = stryker()
    drive(model, 100)
    grid = model.grid
    gone = grid.allocated_keys()[1]
    grid.release_tile(gone)
    tau = model.params['soil.time_constant_s']
    grid.shift_last_update(5.0)
    grid.relax_all(model.time_s, tau)
    model.save_state(tmp_path / 'soil.npz')
    loaded = stryker()
    loaded.load_state(tmp_path / 'soil.npz')
    assert gone not in loaded.grid.allocated_keys()
    assert_same_tiles(tiles_by_key(grid), tiles_by_key(loaded.grid))


def test_a_pending_snapshot_keeps_a_released_tile_as_it_was():
    model = stryker()
    drive(model, 100)
    grid = model.grid
    n = grid.n_tiles
    before = {key: grid.export_tile(key)['state'] for key in grid.allocated_keys()}
    pending = model.grid.begin_snapshot(model.time_s)
    key = grid.allocated_keys()[0]
    grid.release_tile(key)
    # The freed slot is reused by a new tile, and the others are written by the drive.
    grid.tile_slot(10**6, 10**6)
    drive(model, 50)
    state = pending.collect()
    assert state.n_tiles == n
    layout = grid.layout
    for i, k in enumerate(map(tuple, state.tile_keys.tolist())):
        rows = before[k]
        for f, field in enumerate(
            (state.density_kg_m3, state.plastic_density_kg_m3, state.max_stress_pa,
             state.last_update_s)
        ):
            assert field[i].tobytes() == layout.to_columns(rows[None, :, f])[0].tobytes()


def test_refused_restores_say_what_to_do_in_one_line(tmp_path):
    model = stryker()
    drive(model, 20)
    grid = model.grid
    key = grid.allocated_keys()[0]
    arrays = grid.export_tile(key)
    with pytest.raises(ValueError, match='allocated already; release it') as info:
        grid.restore_tile(key, arrays)
    assert '\n' not in str(info.value)
    grid.release_tile(key)
    with pytest.raises(ValueError, match='another grid'):
        grid.restore_tile(key, {'state': arrays['state'][:-1]})
    with pytest.raises(ValueError, match='terrain-code map'):
        grid.restore_tile(key, {**arrays, 'code_index': np.zeros(grid.cells_per_tile, np.uint8)})
    mapped = TerrainModel(
        {'soil.map_file': two_code_map(tmp_path), 'grid.resident_radius_m': 0.0}
    ).grid
    with pytest.raises(ValueError, match='terrain-code map'):
        mapped.restore_tile(key, arrays)
    with pytest.raises(KeyError, match='not allocated'):
        grid.release_tile(key)
    assert grid.restore_tile(key, arrays) >= 0
