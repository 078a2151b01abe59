"""A release of a tile far from the wheels keeps the step's tile table (issue 13 §2)."""

from __future__ import annotations

from terrain_soil.core.model import TerrainModel
from test_tile_api import drive


def _model() -> TerrainModel:
    return TerrainModel({'grid.resolution_m': 0.1, 'grid.resident_radius_m': 0.0})


def test_a_far_release_keeps_the_table_and_the_other_blocks():
    model = _model()
    drive(model, 30)
    grid = model.grid
    far = (10**6, 0)
    grid.tile_slot(*far)
    table, blocks = grid._table_key, dict(grid._blocks)
    generation, table_generation = grid.generation, grid.table_generation
    assert table is not None and blocks
    grid.release_tile(far)
    assert grid._table_key is table and grid._blocks == blocks  # nothing to rebuild
    # The stencils' element indices stay valid, so the step keeps its topology.
    assert grid.generation == generation + 1 and grid.table_generation == table_generation


def test_a_release_under_the_wheels_drops_the_blocks_that_hold_it():
    model = _model()
    drive(model, 30)
    grid = model.grid
    slots = {int(s) for s in grid._table[0].tolist()}
    key = next(k for k in grid.allocated_keys() if grid._slots[k] in slots - {0})
    holding = {b for b in grid._blocks if b[0] <= key[0] <= b[2] and b[1] <= key[1] <= b[3]}
    others = set(grid._blocks) - holding
    assert holding
    arrays = grid.export_tile(key)
    table_generation = grid.table_generation
    grid.release_tile(key)
    assert grid._table_key is None and grid.table_generation == table_generation + 1
    assert not holding & set(grid._blocks) and others <= set(grid._blocks)
    grid.restore_tile(key, arrays)


def test_a_drive_with_far_and_near_releases_is_bit_identical():
    plain, released = _model(), _model()
    expected = drive(plain, 90)
    got = drive(released, 30)
    grid = released.grid
    for k in range(30):
        grid.tile_slot(10**6 + k, 0)
    for step in range(60):
        far = (10**6 + step % 30, 0)
        if far in grid._slots:
            grid.release_tile(far)  # the table stays
        if step % 10 == 0:  # a tile under the wheels out and back in, in another slot
            slots = {int(s) for s in grid._table[0].tolist()}
            key = next(k for k in grid.allocated_keys() if grid._slots[k] in slots - {0})
            arrays = grid.export_tile(key)
            grid.release_tile(key)
            grid.tile_slot(10**7 + step, 0)  # takes the freed slot
            grid.restore_tile(key, arrays)
        got += drive(released, 1)
    assert got == expected
