"""Tests of the tile residency policy against a small fake grid with the tile API."""

from __future__ import annotations

import errno

import numpy as np
import pytest
from terrain_soil.core import tile_store
from terrain_soil.core.residency import Residency
from terrain_soil.core.tile_store import grid_signature, TileStore, TileStoreError

TILE_M = 1.6  # 32 cells of 5 cm


class FakeGrid:
    """A dict of tiles honouring the soil grid's tile API (and its missing-tile hook)."""

    resolution_m = 0.05
    tile_cells = 32
    layer_bottoms_m = [0.1, 0.3]

    def __init__(self) -> None:
        self.tiles: dict[tuple[int, int], dict[str, np.ndarray]] = {}
        self.slots: dict[tuple[int, int], int] = {}
        self.on_missing_tile = None
        self.fresh: list[tuple[int, int]] = []

    def tile_slot(self, tile_x: int, tile_y: int) -> int:
        key = (tile_x, tile_y)
        if key not in self.tiles:
            arrays = self.on_missing_tile(key) if self.on_missing_tile else None
            if arrays is None:
                arrays = {'state': np.full((2, 16, 4), 1550.0)}
                self.fresh.append(key)
            self.tiles[key] = {k: np.array(v, copy=True) for k, v in arrays.items()}
            self.slots[key] = len(self.slots)
        return self.slots[key]

    def export_tile(self, key):
        return {k: v.copy() for k, v in self.tiles[key].items()}

    def release_tile(self, key) -> None:
        del self.tiles[key]

    def restore_tile(self, key, arrays) -> int:
        if key in self.tiles:
            raise ValueError(f'tile {key} is resident')
        self.tiles[key] = {k: np.array(v, copy=True) for k, v in arrays.items()}
        self.slots.setdefault(key, len(self.slots))
        return self.slots[key]

    def allocated_keys(self):
        return list(self.tiles)

    @property
    def n_tiles(self) -> int:
        return len(self.tiles)


def rutted(key: tuple[int, int]) -> dict[str, np.ndarray]:
    """Return a tile with a rut band of values that use every mantissa bit."""
    rng = np.random.default_rng(abs(hash(key)) % 2**32)
    state = np.full((2, 16, 4), 1550.0)
    state[:, 4:9, 0] += rng.uniform(0.0, 80.0, (2, 5))
    state[:, 4:9, 3] = rng.uniform(0.0, 100.0, (2, 5))
    return {'state': state}


def line_grid(n: int) -> tuple[FakeGrid, dict]:
    """Return a grid of ``n`` rutted tiles along +x from the origin, and their copies."""
    grid = FakeGrid()
    originals = {}
    for i in range(n):
        originals[(i, 0)] = rutted((i, 0))
        grid.restore_tile((i, 0), originals[(i, 0)])
    return grid, originals


@pytest.fixture
def store(tmp_path):
    s = TileStore(tmp_path / 'spill', signature=grid_signature(FakeGrid()))
    yield s
    s.close()


def settle(residency: Residency, xy, velocity=(0.0, 0.0), calls: int = 200) -> None:
    """Call maintain until its queues drain, letting the store's thread finish each time."""
    for _ in range(calls):
        residency.maintain([xy], [velocity])
        residency.store.flush()


def assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes()


def test_far_tiles_spill_oldest_first_within_the_budget(store):
    grid, originals = line_grid(60)  # 96 m of tiles, allocated from the origin on
    residency = Residency(
        grid, store, 20.0, tiles_per_call=3, checks_per_call=20, allocate_per_call=0,
        work_per_call=99,
    )
    residency.maintain([(0.0, 0.8)], [(0.0, 0.0)])
    far = {k for k in originals if (k[0] * TILE_M) > 20.0}
    # The 20 oldest were checked: 13..19 are far, 3 of them go (the per-call budget).
    assert set(store.keys()) == {(13, 0), (14, 0), (15, 0)}
    residency.maintain([(0.0, 0.8)], [(0.0, 0.0)])
    # The far ones over the budget come first in the next call.
    assert set(store.keys()) == {(k, 0) for k in range(13, 19)}
    settle(residency, (0.0, 0.8))
    assert set(store.keys()) == far
    assert set(grid.allocated_keys()) == set(originals) - far
    assert residency.counts['spilled'] == len(far)


def test_near_tiles_go_to_the_back_of_the_queue(store):
    grid, originals = line_grid(30)
    residency = Residency(
        grid, store, 20.0, tiles_per_call=8, checks_per_call=5, check_every=1,
        allocate_per_call=0, work_per_call=99,
    )
    for _ in range(2):  # tiles 0..9: near, to the back
        residency.maintain([(0.0, 0.8)], [(0.0, 0.0)])
    assert len(store) == 0
    residency.maintain([(0.0, 0.8)], [(0.0, 0.0)])  # 10..14: 13 and 14 are far
    assert set(store.keys()) == {(13, 0), (14, 0)}
    for _ in range(3):  # 15..29
        residency.maintain([(0.0, 0.8)], [(0.0, 0.0)])
    assert len(store) == 17
    # At the far end the tiles checked first are the ones sent to the back: 0..12.
    residency.maintain([(29 * TILE_M, 0.8)], [(0.0, 0.0)])
    store.flush()
    assert {(k, 0) for k in range(5)} <= set(store.keys())


def test_restores_and_spills_keep_to_the_budget(store):
    grid, originals = line_grid(60)
    residency = Residency(grid, store, 20.0, tiles_per_call=2, allocate_per_call=0)
    settle(residency, (0.0, 0.8))
    assert len(store) == 47
    # Jump to the far end: 30 spilled tiles are near at once, and 30 resident ones far.
    counts = dict(residency.counts)
    for _ in range(300):
        residency.maintain([(59 * TILE_M, 0.8)], [(0.0, 0.0)])
        store.flush()
        for name in ('restored', 'spilled'):
            assert residency.counts[name] - counts[name] <= 2
        counts = dict(residency.counts)
    # Back within 20 m less the margin (3.2 m) of the point: tiles 48..59.
    assert counts['restored'] == 12 and {(k, 0) for k in range(48, 60)} <= set(grid.tiles)
    assert (0, 0) not in grid.tiles
    for key in originals:
        arrays = grid.tiles[key] if key in grid.tiles else store.get(key)
        assert_same(arrays, originals[key])


def test_a_call_moves_no_more_tiles_than_its_work(store):
    grid, originals = line_grid(60)
    residency = Residency(
        grid, store, 20.0, tiles_per_call=8, allocate_per_call=8, work_per_call=3,
        lookahead_s=1.0, reach_m=2.0,
    )
    moved = 0
    for i in range(400):  # out along the line and back: spills, restores, allocations
        x_m = 0.2 * i if i < 200 else 0.2 * (400 - i)
        residency.maintain([(x_m, 0.8)], [(10.0 if i < 200 else -10.0, 0.0)])
        store.flush()
        total = sum(residency.counts[k] for k in ('spilled', 'restored', 'allocated'))
        assert total - moved <= 3
        moved = total
    assert residency.counts['spilled'] > 20 and residency.counts['restored'] > 20
    for key in originals:
        arrays = grid.tiles[key] if key in grid.tiles else store.get(key)
        assert_same(arrays, originals[key])


def test_the_tiles_ahead_are_the_swept_box_of_the_wheels_nearest_first(store):
    grid = FakeGrid()
    residency = Residency(grid, store, 50.0, lookahead_s=2.0, reach_m=1.0)
    wheels = np.array([(0.5, 0.5), (0.5, 2.5), (4.5, 0.5), (4.5, 2.5)])  # one vehicle
    ahead = residency._ahead(wheels, np.tile((10.0, 0.0), (4, 1)), residency._groups(wheels))
    # The box x 0.5..4.5, y 0.5..2.5 swept 20 m along +x, widened by 1 m.
    last = int((24.5 + 1.0) // TILE_M)
    expected = {(x, y) for x in range(-1, last + 1) for y in (-1, 0, 1, 2)}
    assert set(ahead) == expected and len(ahead) == len(expected)
    assert [k[0] for k in ahead] == sorted(k[0] for k in ahead)  # nearest first
    back = residency._ahead(wheels, np.tile((-10.0, 0.0), (4, 1)), residency._groups(wheels))
    assert [k[0] for k in back] == sorted((k[0] for k in back), reverse=True)
    # Two vehicles far apart: two boxes, not the box of both.
    two = np.vstack((wheels, wheels + (500.0, 0.0)))
    assert len(residency._groups(two)) == 2
    both = residency._ahead(two, np.zeros((8, 2)), residency._groups(two))
    # Each box widened by 1 m: x -0.5..5.5 m (5 tiles) and 499.5..505.5 m (4), 4 rows.
    assert len(both) == 5 * 4 + 4 * 4
    # A diagonal drive takes every tile within reach of each wheel's path.
    v = np.tile((7.0, 7.0), (4, 1))
    diagonal = set(residency._ahead(wheels, v, residency._groups(wheels)))
    for f in np.linspace(0.0, 1.0, 200):
        for x, y in wheels + f * 2.0 * v[0]:
            for dx in (-1.0, 0.0, 1.0):
                for dy in (-1.0, 0.0, 1.0):
                    key = (int(np.floor((x + dx) / TILE_M)), int(np.floor((y + dy) / TILE_M)))
                    assert key in diagonal


def test_tiles_the_grid_allocated_itself_are_spilled_too(store):
    grid, _ = line_grid(5)
    residency = Residency(grid, store, 20.0, allocate_per_call=0)
    grid.tile_slot(40, 0)  # a step's own new tile, 64 m away
    settle(residency, (0.0, 0.8), calls=5)
    assert set(store.keys()) == {(40, 0)}


def test_spilled_tiles_come_back_bit_exact(store):
    grid, originals = line_grid(60)
    residency = Residency(grid, store, 20.0, tiles_per_call=4, allocate_per_call=0)
    settle(residency, (0.0, 0.8))
    assert (50, 0) not in grid.tiles
    settle(residency, (59 * TILE_M, 0.8))  # drive to the far end: the near end spills
    assert (50, 0) in grid.tiles and (0, 0) not in grid.tiles
    settle(residency, (0.0, 0.8))
    assert residency.counts['restored'] > 0
    for key in originals:
        arrays = grid.tiles[key] if key in grid.tiles else store.get(key)
        assert_same(arrays, originals[key])
    assert grid.fresh == []  # nothing was made anew over a spilled tile


def spilled_far_tile(store):
    """Spill the far tiles of a line of 40, (30, 0) among them; (grid, residency, originals)."""
    grid, originals = line_grid(40)
    residency = Residency(
        grid, store, 20.0, tiles_per_call=50, allocate_per_call=0, work_per_call=99
    )
    settle(residency, (0.0, 0.8), calls=3)
    assert (30, 0) in store
    return grid, residency, originals


def test_the_step_finds_a_spilled_tile_through_the_hook(store):
    grid, residency, originals = spilled_far_tile(store)
    grid.tile_slot(30, 0)  # what a step does; prefetch has not brought it back
    assert_same(grid.tiles[(30, 0)], originals[(30, 0)])
    assert (30, 0) not in store and grid.fresh == []
    assert residency.ensure([(31, 0), (32, 0), (5, 5)]) == 2
    assert_same(grid.tiles[(31, 0)], originals[(31, 0)])


def test_tiles_ahead_are_allocated_a_few_per_call(store):
    grid = FakeGrid()
    grid.tile_slot(0, 0)
    residency = Residency(
        grid, store, 50.0, allocate_per_call=2, lookahead_s=2.0, reach_m=2.0
    )
    for _ in range(40):
        fresh = len(grid.fresh)
        residency.maintain([(0.8, 0.8)], [(10.0, 0.0)])
        assert len(grid.fresh) - fresh <= 2
    assert len(grid.fresh) > 1 + 2
    # 20 m ahead plus 2 m of reach, 2 m to each side.
    xs = {k[0] for k in grid.tiles}
    assert min(xs) == -1 and max(xs) == int(np.floor((0.8 + 20.0 + 2.0) / TILE_M))
    assert {k[1] for k in grid.tiles} == {-1, 0, 1}


def test_a_full_disk_keeps_tiles_resident_and_stops_spilling(store, monkeypatch):
    grid, originals = line_grid(30)
    residency = Residency(
        grid, store, 20.0, tiles_per_call=2, allocate_per_call=0, work_per_call=99
    )
    store.put((99, 0), rutted((99, 0)))  # record the layout while the disk has room
    store.flush()
    store.take((99, 0))

    def no_space(src, dst):
        raise OSError(errno.ENOSPC, 'No space left on device')

    monkeypatch.setattr(tile_store.os, 'replace', no_space)
    residency.maintain([(0.0, 0.8)], [(0.0, 0.0)])
    store.flush()
    with pytest.raises(TileStoreError) as info:
        residency.maintain([(0.0, 0.8)], [(0.0, 0.0)])
    assert 'full' in str(info.value) and '\n' not in str(info.value)
    assert not residency.spilling
    assert set(grid.allocated_keys()) == set(originals)
    for key in originals:
        assert_same(grid.tiles[key], originals[key])
    settle(residency, (0.0, 0.8), calls=5)  # no second error, nothing spilled
    assert len(store) == 0 and residency.counts['failed'] == 2


def test_a_store_of_another_grid_is_refused(tmp_path):
    TileStore(tmp_path, signature=grid_signature(FakeGrid())).close()

    class Coarser(FakeGrid):
        resolution_m = 0.1

    with pytest.raises(TileStoreError) as info:
        TileStore(tmp_path, signature=grid_signature(Coarser()))
    assert 'another soil grid' in str(info.value)
    with TileStore(tmp_path / 'other', signature=grid_signature(Coarser())) as other:
        with pytest.raises(TileStoreError, match='another soil grid'):
            Residency(FakeGrid(), other, 20.0)


def test_all_tiles_sees_resident_and_spilled_tiles(store):
    grid, originals = line_grid(40)
    residency = Residency(
        grid, store, 20.0, tiles_per_call=50, allocate_per_call=0, work_per_call=99
    )
    settle(residency, (0.0, 0.8), calls=3)
    assert len(store) > 0 and len(grid.tiles) < 40
    seen = dict(residency.all_tiles())
    assert seen.keys() == originals.keys()
    for key in originals:
        assert_same(seen[key], originals[key])
    assert residency.restore_all() > 0
    assert len(store) == 0 and set(grid.tiles) == set(originals)


def test_clear_forgets_spilled_tiles(store):
    grid, _ = line_grid(40)
    residency = Residency(
        grid, store, 20.0, tiles_per_call=50, allocate_per_call=0, work_per_call=99
    )
    settle(residency, (0.0, 0.8), calls=3)
    residency.clear()
    assert len(store) == 0
    assert grid.tile_slot(39, 0) >= 0 and grid.fresh == [(39, 0)]


def test_radius_smaller_than_the_reach_is_refused(store):
    with pytest.raises(ValueError, match='must exceed reach_m'):
        Residency(FakeGrid(), store, 5.0, reach_m=5.0)


def test_spilled_tiles_rest_as_the_resident_ones(store):
    grid, originals = line_grid(40)
    residency = Residency(
        grid, store, 20.0, tiles_per_call=50, allocate_per_call=0, work_per_call=99
    )
    settle(residency, (0.0, 0.8), calls=3)
    assert (30, 0) in store and (31, 0) in store
    for gap_s in (0.3, 1.7):
        residency.shift_last_update(gap_s)  # with the grid's own shift of its tiles
    expected = originals[(30, 0)]['state'].copy()
    expected[..., 3] -= 0.3
    expected[..., 3] -= 1.7
    assert_same(dict(residency.all_tiles())[(30, 0)], {'state': expected})
    assert residency.ensure([(30, 0)]) == 1
    assert_same(grid.tiles[(30, 0)], {'state': expected})
    grid.tile_slot(31, 0)  # through the hook
    assert grid.tiles[(31, 0)]['state'][..., 3].tobytes() == (
        originals[(31, 0)]['state'][..., 3] - 0.3 - 1.7
    ).tobytes()


def test_a_drive_with_spilling_is_bit_identical_to_one_without(tmp_path):
    from terrain_soil.core.model import TerrainModel
    from terrain_soil.core.vehicle import wheel_states_from_vehicle

    def drive(spill: bool) -> tuple[list[float], int, int]:
        model = TerrainModel({'grid.resolution_m': 0.1})
        if not hasattr(model.grid, 'export_tile'):
            pytest.skip('the soil grid has no tile API yet')
        p = model.params
        residency = None
        if spill:
            store = TileStore(tmp_path, signature=grid_signature(model.grid))
            residency = Residency(model.grid, store, 9.0, reach_m=1.0, margin_m=3.0)
        spin = np.full(len(p.wheel_names), 3.0 * 1.05 / model.rolling_radius_m)
        energy, spilled, back = [], 0, 0
        for leg, yaw in ((0, 0.0), (1, np.pi)):
            for i in range(600):
                x = 4.0e5 + (0.05 * i if leg == 0 else 30.0 - 0.05 * i)
                wheels = wheel_states_from_vehicle(
                    p, x_m=x, y_m=3.0e6, yaw_rad=yaw, vx_m_s=3.0, vy_m_s=0.0,
                    yaw_rate_rad_s=0.0, spin_rad_s=spin,
                )
                energy.append(float(model.step(1.0 / 60.0, wheels).power_compaction_w.sum()))
                if residency is not None:
                    points = np.stack((wheels.x_m, wheels.y_m), axis=1)
                    v = (3.0 * np.cos(yaw), 3.0 * np.sin(yaw))
                    residency.maintain(points, np.broadcast_to(v, points.shape))
                    spilled = max(spilled, len(store))
                    if i % 50 == 0:
                        store.flush()  # let the writes and reads land now and then
        if residency is not None:
            back = residency.counts['restored'] + residency.counts['ensured']
            residency.close()
        return energy, spilled, back

    plain, _, _ = drive(False)
    spilled_energy, spilled, back = drive(True)
    assert spilled > 0 and back > 0
    assert spilled_energy == plain  # every step's compaction power, bit for bit


def test_without_the_hook_the_stored_tile_wins_over_one_made_anew(store):
    grid, residency, originals = spilled_far_tile(store)
    grid.on_missing_tile = None  # a grid that does not ask
    grid.tile_slot(30, 0)
    assert grid.fresh == [(30, 0)]
    settle(residency, (30 * TILE_M, 0.8), calls=10)
    assert residency.counts['overwritten'] == 1
    assert_same(grid.tiles[(30, 0)], originals[(30, 0)])
