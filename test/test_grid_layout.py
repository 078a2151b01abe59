"""The grid's compact layout: coarse layers store only their own cells, same results."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from terrain_soil.core.fleet import FleetModel
from terrain_soil.core.grid import SoilGrid
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.vehicle import wheel_states_from_vehicle
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'config'
RADIUS_M, SPEED_M_S, DT_S = 6.0, 3.0, 0.004
# SHA-256 of the drives below, computed with the full-width layout (every layer a row
# of every column, before the grid stored coarse layers' own cells only).
FULL_WIDTH_DIGESTS = {
    'stryker': '6aa229bd562c3dc5b9c6a8fe06f47c92b533b1ef8f901b32b679396f7a3b8890',
    'map': '4500d5d765576665050b0e58ad5d76fefcd0a914d0afdadfe2780eab9468d74f',
    'fleet': 'd88040420b6e2fafcb2187c149a10136aafda091aa4b6a81bd08228fc6c9c0b9',
    # 100 steps, saved, loaded into a new model, 100 steps more (the wheel tables).
    'saved': '476f192207b50186ac18e4ed6ea0c9ee05255be7759a41f43ef94fa16a0c29bc',
}
# The last sinkage [m] and energy [J] of the Stryker drive, full-width layout.
FULL_WIDTH_SINKAGE_M = [
    0.0033394916122171893, 0.00280912885855574, 0.0038166298320774883, 0.0034452874051263548,
    0.005436512804293415, 0.00476510377751054, 0.003666395271700944, 0.004736781001461533,
]
FULL_WIDTH_ENERGY_J = 32232.365412739655


def stryker() -> TerrainModel:
    # The grid on its own: no spill store allocating ahead (test/test_spill.py has that).
    params = TerrainParams.from_yaml(CONFIG / 'stryker_cl.yaml')
    return TerrainModel(params.replace({'grid.resident_radius_m': 0.0}))


def circle(model: TerrainModel, t_s: float, phase_rad: float = 0.0):
    """Wheel states on a 6 m circle at 3 m/s, far from the origin."""
    p = model.params
    yaw = SPEED_M_S / RADIUS_M * t_s + phase_rad
    spin = np.full(len(p.wheel_names), SPEED_M_S * 1.05 / model.rolling_radius_m)
    return wheel_states_from_vehicle(
        p, x_m=4.0e5 + RADIUS_M * np.sin(yaw), y_m=3.0e6 + RADIUS_M * (1.0 - np.cos(yaw)),
        yaw_rad=yaw, vx_m_s=SPEED_M_S, vy_m_s=0.0, yaw_rate_rad_s=SPEED_M_S / RADIUS_M,
        spin_rad_s=spin,
    )


def drive_digest(model: TerrainModel, steps: int, sha=None):
    """Step along the circle; the digest of every wheel table and vehicle row."""
    sha = sha or hashlib.sha256()
    result = None
    for _ in range(steps):
        result = model.step(DT_S, circle(model, model.time_s))
        sha.update(result.wheel_table().tobytes())
        sha.update(result.vehicle_row().tobytes())
    return sha, result


def two_code_map(tmp_path: Path) -> str:
    """Map of two soils of other densities, the boundary across the circle."""
    from PIL import Image

    image = np.ones((40, 40), np.uint8)
    image[:, 20:] = 2
    Image.fromarray(image).save(tmp_path / 'codes.png')
    meta = {
        'image': 'codes.png', 'mode': 'raw', 'resolution': 0.5,
        'origin': [4.0e5 - 10.0, 3.0e6 - 10.0, 0.0],
        'codes': {
            1: {'name': 'field'},
            2: {'name': 'dense', 'bulk_density_g_cm3': 1.40, 'saturation_pct': 80.0},
        },
    }
    path = tmp_path / 'map.yaml'
    path.write_text(yaml.safe_dump(meta))
    return str(path)


def columns_digest(model: TerrainModel, sha) -> str:
    cols = model.grid.columns(
        now_s=model.time_s, time_constant_s=model.params['soil.time_constant_s']
    )
    for name in ('x_m', 'y_m', 'rut_depth_m', 'density_kg_m3'):
        sha.update(np.ascontiguousarray(cols[name]).tobytes())
    return sha.hexdigest()


# --- the layout -------------------------------------------------------------------------------
def test_coarse_layers_store_only_their_own_cells():
    grid = stryker().grid
    assert grid.layer_level.tolist() == [0, 0, 0, 1, 1, 2, 2]
    assert grid.layout.layer_cells.tolist() == [1024, 1024, 1024, 256, 256, 64, 64]
    assert grid.elements_per_tile == 3712 and grid.state.shape[1:] == (3712, 4)
    # 3.625 elements of 32 B a column: within the 128 B of issue 13 (224 B full width).
    assert grid.bytes_per_column == 116.0
    grid.tile_slot(0, 0)
    grid.tile_slot(5, -3)
    assert grid.memory_bytes == 2 * 3712 * 32
    fine = SoilGrid(0.05, 32, grid.layer_bottoms_m, 1250.0, 1e5, coarsen_depth_ratio=0.0)
    assert fine.bytes_per_column == 224.0


def test_element_index_is_the_layer_offset_plus_the_cell_in_the_layer():
    model = stryker()
    grid = model.grid
    st = model.stencils.stencil_set(np.array([3]), np.array([30]))
    cx = np.array([250_000 * 32 - 3], dtype=np.int64)
    cy = np.array([-10 * 32 + 1], dtype=np.int64)
    u_elem, _, inverse = grid.stencil_elements(
        cx, cy, st.level, st.dx, st.dy, st.layer, st.half_extent_cells
    )
    e = u_elem[inverse].reshape(st.dx.shape)
    lv = st.level
    ax = ((cx[:, None] >> lv) + st.dx) << lv
    ay = ((cy[:, None] >> lv) + st.dy) << lv
    slot = np.vectorize(lambda x, y: grid._slots[(x, y)])(ax >> 5, ay >> 5)
    local = (((ay & 31) >> lv) << (5 - lv)) + ((ax & 31) >> lv)
    expected = slot * grid.elements_per_tile + grid.layout.layer_offset[st.layer] + local
    assert (e == expected).all()
    # The element's anchor column and layer, as the kernels read them.
    within = e % grid.elements_per_tile
    assert (grid.layout.element_layer[within] == st.layer).all()
    assert (grid.layout.element_column[within] == ((ay & 31) << 5) + (ax & 31)).all()


def test_the_order_of_elements_is_the_full_width_layouts():
    """Old index (layer row of every column) to new is increasing: sorts are unchanged."""
    layout = stryker().grid.layout
    old = layout.element_layer * 1024 + layout.element_column
    assert (np.diff(old) > 0).all()


def test_columns_round_trip_through_the_saved_layout():
    grid = stryker().grid
    layout = grid.layout
    rng = np.random.default_rng(3)
    values = rng.uniform(1200.0, 1500.0, (2, grid.elements_per_tile))
    spread = layout.to_columns(values)
    assert spread.shape == (2, 7, 1024)
    assert (layout.from_columns(spread) == values).all()
    # Every column of a coarse cell holds the cell's element: columns 0..3 of row 0..3
    # are one cell of layer 5 (4 columns wide).
    cell = spread[0, 5].reshape(32, 32)[:4, :4]
    assert (cell == values[0, layout.layer_offset[5]]).all()
    # Per-layer views write through.
    grid.tile_slot(0, 0)
    grid.layer_values(grid.density, 6)[0] += 1.0
    assert (grid.density[0, layout.layer_slice(6)] == 1251.0).all()
    assert (grid.density[0, : layout.layer_offset[6]] == 1250.0).all()


# --- same arithmetic ------------------------------------------------------------------------
def test_a_stryker_drive_is_byte_identical_to_the_full_width_layout():
    model = stryker()
    sha, result = drive_digest(model, 300)
    assert result.sinkage_m.tolist() == FULL_WIDTH_SINKAGE_M
    assert result.total_energy_j == FULL_WIDTH_ENERGY_J
    assert columns_digest(model, sha) == FULL_WIDTH_DIGESTS['stryker']


def test_a_drive_across_two_soils_is_byte_identical_to_the_full_width_layout(tmp_path):
    model = TerrainModel({'soil.map_file': two_code_map(tmp_path), 'grid.resident_radius_m': 0.0})
    assert model.grid.soil_codes.density_varies
    sha, _ = drive_digest(model, 300)
    assert columns_digest(model, sha) == FULL_WIDTH_DIGESTS['map']


def test_a_merged_fleet_step_is_byte_identical_to_the_full_width_layout():
    """Two Strykers 1.2 m apart on the circle: every step merges their elements (sorted)."""
    params = TerrainParams.from_yaml(CONFIG / 'stryker_cl.yaml')
    fleet = FleetModel({'a': params, 'b': params})
    sha = hashlib.sha256()
    for _ in range(150):
        t = fleet.models['a'].time_s
        results = fleet.step(DT_S, {
            'a': circle(fleet.models['a'], t), 'b': circle(fleet.models['b'], t, -0.2),
        })
        for name in ('a', 'b'):
            sha.update(results[name].wheel_table().tobytes())
            sha.update(results[name].vehicle_row().tobytes())
    assert sha.hexdigest() == FULL_WIDTH_DIGESTS['fleet']


def test_a_saved_state_loads_and_drives_on_as_the_full_width_layout_did(tmp_path):
    model = stryker()
    drive_digest(model, 100)
    model.save_state(tmp_path / 'soil.npz')
    loaded = stryker()
    loaded.load_state(tmp_path / 'soil.npz')
    sha = hashlib.sha256()
    for _ in range(100):
        sha.update(loaded.step(DT_S, circle(loaded, loaded.time_s)).wheel_table().tobytes())
    assert sha.hexdigest() == FULL_WIDTH_DIGESTS['saved']


def test_a_file_of_the_full_width_layout_is_read_at_the_anchor_columns(tmp_path):
    """The old layout left a coarse cell's other columns undisturbed: only anchors count."""
    model = stryker()
    drive_digest(model, 50)
    path = tmp_path / 'new.npz'
    model.save_state(path)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    layout = model.grid.layout
    anchor = np.zeros((7, 1024), dtype=bool)
    anchor[layout.element_layer, layout.element_column] = True
    for name in ('density', 'plastic_density', 'max_stress', 'last_update'):
        old = arrays[name].copy()
        old[:, ~anchor] = arrays[name][0, 0, 0] if name != 'last_update' else 0.0
        arrays[name] = old
    arrays['format'] = np.array(1)
    old_path = tmp_path / 'old.npz'
    np.savez_compressed(old_path, **arrays)
    a, b = stryker(), stryker()
    a.load_state(path)
    b.load_state(old_path)
    n = a.grid.n_tiles
    assert a.grid.state[:n].tobytes() == b.grid.state[:n].tobytes()


def test_without_coarse_layers_the_layout_is_a_row_per_layer_of_every_column():
    model = TerrainModel({'grid.coarsen_depth_ratio': 0.0})
    layout = model.grid.layout
    assert model.grid.elements_per_tile == 7 * 1024
    assert (layout.element_layer * 1024 + layout.element_column == np.arange(7 * 1024)).all()
    drive_digest(model, 40)
    cols = model.grid.columns()
    n = model.grid.n_tiles
    assert cols['density_kg_m3'].shape == (n * 1024, 7)
    assert (cols['density_kg_m3'].reshape(n, 1024, 7).transpose(0, 2, 1).reshape(n, -1)
            == model.grid.density[:n]).all()
