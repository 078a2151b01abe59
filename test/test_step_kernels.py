"""The compiled kernels of the model step give the bits of the NumPy they replace."""

from __future__ import annotations

import numpy as np
import pytest
from terrain_soil import physics
from terrain_soil.core.grid_kernels import merge_elements
from terrain_soil.core.lowering import block_lowering, lowering_blocks, surface_lowering
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.patch_stress import uniform_patch_sigma_z
from terrain_soil.core.vehicle import wheel_states_from_vehicle

F32 = np.float32


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


@pytest.mark.parametrize('seed', range(6))
def test_the_fused_patch_stress_has_the_bits_of_patch_sigma_z(seed):
    rng = np.random.default_rng(seed)
    w, n = int(rng.integers(1, 12)), int(rng.integers(1, 700))
    p = rng.uniform(1e4, 3e5, w).astype(F32)
    tx, ty = rng.uniform(-3e4, 3e4, (2, w)).astype(F32)
    length = rng.uniform(0.05, 0.6, w).astype(F32)
    xi, eta = rng.uniform(-1.0, 1.0, (2, w, n)).astype(F32)
    depth = rng.uniform(0.005, 0.5, (w, n)).astype(F32)
    expected = physics.patch_sigma_z(
        p[:, None], tx[:, None], ty[:, None], length[:, None], F32(0.35), xi, eta, depth
    )
    got = uniform_patch_sigma_z(p, tx, ty, length, 0.35, xi, eta, depth)
    assert got.dtype == expected.dtype == F32
    assert bits(got) == bits(expected)


def test_the_fused_patch_stress_takes_scalars_and_read_only_rows():
    rng = np.random.default_rng(7)
    xi, eta = rng.uniform(-1.0, 1.0, (2, 3, 50)).astype(F32)
    depth = np.broadcast_to(rng.uniform(0.01, 0.5, 50).astype(F32), xi.shape)
    expected = physics.patch_sigma_z(
        F32(9e4), F32(0.0), F32(0.0), F32(0.3), F32(0.35), xi, eta, depth
    )
    got = uniform_patch_sigma_z(9e4, 0.0, 0.0, 0.3, 0.35, xi, eta, depth)
    assert bits(got) == bits(expected)


def driven(params: dict) -> TerrainModel:
    """Drive a Stryker 120 steps of 1 ms at 3 m/s on a 6 m circle."""
    model = TerrainModel({'grid.resolution_m': 0.05, **params})
    spin = np.full(len(model.wheel_names), 3.0 * 1.05 / model.rolling_radius_m)
    for _ in range(120):
        yaw = 0.5 * model.time_s
        model.step(0.001, wheel_states_from_vehicle(
            model.params, x_m=4.0e5 + 6.0 * np.sin(yaw), y_m=3.0e6 + 6.0 * (1.0 - np.cos(yaw)),
            yaw_rad=yaw, vx_m_s=3.0, vy_m_s=0.0, yaw_rate_rad_s=0.5, spin_rad_s=spin,
        ))
    return model


def column_sums(rows, u_elem, level, thickness, rho0, codes, shift, offset, layer, column):
    """Sum the lowering element by element, as the kernel did before it shared blocks."""
    mask, per_tile = (1 << shift) - 1, len(layer)
    out = []
    for e in u_elem.tolist():
        tile, base = e // per_tile, (e // per_tile) * per_tile
        k, col = layer[e - base], column[e - base]
        cx, cy, span = col & mask, col >> shift, 1 << level[k]
        total = 0.0
        for j in range(k):
            lj, acc, count = level[j], 0.0, 0
            for ay in range((cy >> lj) << lj, cy + span, 1 << lj):
                row0 = base + offset[j] + ((ay >> lj) << (shift - lj))
                for ax in range((cx >> lj) << lj, cx + span, 1 << lj):
                    r0 = rho0[codes[tile, (ay << shift) + ax]] if len(codes) else rho0[0]
                    acc += 1.0 - r0 / rows[row0 + (ax >> lj), 0]
                    count += 1
            total += thickness[j] * acc / count
        r0 = rho0[codes[tile, col]] if len(codes) else rho0[0]
        out.append(total + 0.5 * thickness[k] * (1.0 - r0 / rows[e, 0]))
    return np.array(out)


def test_the_lowering_by_column_blocks_has_the_bits_of_the_column_sums():
    model = driven({})
    grid, topo = model.grid, model.stencils.topology(*model.grid.cell_of(
        model.patches.centre_x_m, model.patches.centre_y_m))
    layout = grid.layout
    rows = grid.state.reshape(-1, 4)
    rho0, codes = grid.density_codes()
    u_elem = topo.u_elem
    expected = column_sums(
        rows, u_elem, grid.layer_level.tolist(), grid.layer_thickness_m.tolist(),
        rho0, codes, grid.tile_shift, layout.layer_offset.tolist(),
        layout.element_layer.tolist(), layout.element_column.tolist(),
    )
    layers = (grid.layer_level, grid.layer_thickness_m, rho0, codes, grid.tile_shift)
    got = surface_lowering(
        rows, u_elem, *layers, layout.layer_offset, layout.element_layer, layout.element_column
    )
    assert bits(got) == bits(expected)
    blocks = lowering_blocks(
        u_elem, grid.layer_level, grid.tile_shift, layout.element_layer, layout.element_column
    )
    # Fewer blocks than elements: the layers of one level share their column's sums.
    assert len(blocks[0]) < len(u_elem)
    kept = block_lowering(rows, u_elem, blocks, *layers, layout.layer_offset,
                          layout.element_column)
    assert bits(kept) == bits(expected)
    assert model.stencils.lowering_blocks()[0] is model.stencils.lowering_blocks()[0]


def test_merge_elements_is_numpy_unique_in_the_order_first_met():
    rng = np.random.default_rng(3)
    elements = rng.integers(0, 5000, 9000).astype(np.int64)
    unique = np.empty_like(elements)
    first = np.empty_like(elements)
    inverse = np.empty_like(elements)
    n = merge_elements(elements, unique, first, inverse)
    expected, expected_first = np.unique(elements, return_index=True)
    assert n == len(expected)
    order = np.argsort(unique[:n])
    assert (unique[:n][order] == expected).all()
    assert (first[:n][order] == expected_first).all()
    assert (unique[inverse] == elements).all()
    assert (np.sort(first[:n]) == first[:n]).all()
