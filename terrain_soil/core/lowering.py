"""
The surface lowering of soil elements: how far each lies below where it started.

With ``model.depth_from_surface`` the stresses of a step are taken at each element's
depth below the current (rutted) surface: its original depth less the compression of
the layers above it in its column. :func:`surface_lowering` computes it for a set of
elements; the elements of the layers of one level in one cell (a column block) share
the sums over the layers above, so that they are made once per block
(:func:`lowering_blocks` groups the elements, :func:`block_lowering` sums; the model
keeps the blocks with the topology of its stencils). Bookkeeping and sums only, in the
order the densities were always summed.
"""

from __future__ import annotations

import numba
import numpy as np
from terrain_soil.core.grid_kernels import hash_insert, hash_table

__all__ = ['block_lowering', 'lowering_blocks', 'surface_lowering']


@numba.njit(cache=True, nogil=True)
def lowering_blocks(u_elem, layer_level, shift, element_layer, element_column):  # pragma: no cover
    """
    Group elements by column block for :func:`surface_lowering`: (key, deepest, of, layer).

    A block is a (tile, anchor column, level): the elements of the layers of one level
    in one cell share the sums over the layers above. ``key`` encodes each block,
    ``deepest`` is the deepest layer of its elements, ``of`` the block of each element
    and ``layer`` its layer. It depends on the element indices alone (a topology's).
    """
    per_tile = element_layer.shape[0]
    n = u_elem.shape[0]
    bits, slots, slot_mask = hash_table(n)
    key_of = np.empty(n, dtype=np.int64)
    first = np.empty(n, dtype=np.int64)
    block_of = np.empty(n, dtype=np.int64)
    layer = np.empty(n, dtype=np.int64)
    n_blocks = 0
    for i in range(n):
        e = u_elem[i]
        tile = e // per_tile
        k = element_layer[e - tile * per_tile]
        layer[i] = k
        key = ((tile << (2 * shift)) + element_column[e - tile * per_tile]) * 64 + layer_level[k]
        # The set of SoilGrid.stencil_elements (Fibonacci hashing, linear probing).
        n_blocks = hash_insert(key, i, bits, slots, slot_mask, key_of, first, block_of, n_blocks)
    deepest = np.zeros(n_blocks, dtype=np.int64)
    for i in range(n):
        b = block_of[i]
        deepest[b] = max(deepest[b], layer[i])
    return key_of[:n_blocks], deepest, block_of, layer


@numba.njit(cache=True, nogil=True, error_model='numpy')
def block_lowering(
    rows, u_elem, blocks, layer_level, layer_thickness, initial_density, codes, shift,
    layer_offset, element_column,
):  # pragma: no cover - compiled
    """:func:`surface_lowering` of elements grouped by :func:`lowering_blocks` (``blocks``)."""
    key_of, deepest, block_of, layer = blocks
    mask = (1 << shift) - 1
    per_tile = element_column.shape[0]
    n_layers = layer_level.shape[0]
    # Running total of each block down to the top of each layer it reaches.
    above = np.empty((key_of.shape[0], n_layers))
    for b in range(key_of.shape[0]):
        key = key_of[b]
        span = 1 << (key & 63)
        column = (key >> 6) & ((1 << (2 * shift)) - 1)
        tile = key >> (6 + 2 * shift)
        base = tile * per_tile
        cx = column & mask
        cy = column >> shift
        total = 0.0
        above[b, 0] = total
        for j in range(deepest[b]):
            lj = layer_level[j]
            step = 1 << lj
            x0 = (cx >> lj) << lj
            y0 = (cy >> lj) << lj
            acc = 0.0
            count = 0
            # (while loops: a range with a variable step divides to count its trips)
            ay = y0
            while ay < cy + span:
                row0 = base + layer_offset[j] + ((ay >> lj) << (shift - lj))
                ax = x0
                while ax < cx + span:
                    rho0 = initial_density[0]
                    if codes.shape[0] > 0:
                        rho0 = initial_density[codes[tile, (ay << shift) + ax]]
                    acc += 1.0 - rho0 / rows[row0 + (ax >> lj), 0]
                    count += 1
                    ax += step
                ay += step
            total += layer_thickness[j] * acc / count
            above[b, j + 1] = total
    out = np.empty(u_elem.shape[0])
    rho0 = initial_density[0]
    for i in range(u_elem.shape[0]):
        e = u_elem[i]
        k = layer[i]
        if codes.shape[0] > 0:
            tile = e // per_tile
            rho0 = initial_density[codes[tile, element_column[e - tile * per_tile]]]
        out[i] = above[block_of[i], k] + 0.5 * layer_thickness[k] * (1.0 - rho0 / rows[e, 0])
    return out


@numba.njit(cache=True, nogil=True)
def surface_lowering(
    rows, u_elem, layer_level, layer_thickness, initial_density, codes, shift, layer_offset,
    element_layer, element_column,
):  # pragma: no cover - compiled
    """
    How far the centre of each element lies below where it started [m].

    The compression of every layer above the element in its column (a coarse
    element: the mean over the finer cells above it) plus half its own, from the
    densities as last written: the element's original depth less this is its
    depth below the current (rutted) surface. The lazy rebound since an element
    was last written is left out: it is at most the rebound constant over the
    density (under 2 % of a layer's thickness), and reading it would cost an
    exponential per element read. ``rows`` is the grid state as (elements, 4)
    rows, ``u_elem`` element indices as :meth:`SoilGrid.stencil_elements` returns;
    ``layer_offset``, ``element_layer`` and ``element_column`` are the grid's
    :class:`~terrain_soil.core.grid_layout.TileLayout`.
    ``initial_density`` is the undisturbed density per code index and ``codes`` the
    grid's code index per (tile, column); with no rows in ``codes`` (no map) every
    element has ``initial_density[0]``.

    The elements of the layers of one level in one cell share the sums over the
    layers above the upper one, which are made once, layer after layer in the same
    order (:func:`lowering_blocks`, :func:`block_lowering`: a caller that keeps the
    element indices for several steps keeps the blocks too).
    """
    blocks = lowering_blocks(u_elem, layer_level, shift, element_layer, element_column)
    return block_lowering(
        rows, u_elem, blocks, layer_level, layer_thickness, initial_density, codes, shift,
        layer_offset, element_column,
    )
