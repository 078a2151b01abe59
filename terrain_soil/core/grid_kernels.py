"""
The compiled kernels of the soil grid (:mod:`terrain_soil.core.grid`).

Index bookkeeping and row access only, no physics: a few operations per element
that NumPy would spend a dozen array passes on.

Rows of the state are (density, plastic density, max stress, last update), one per
element; the element of flat index ``e`` is in tile ``e // per_tile`` (the elements
per tile) and its anchor is column ``element_column[e % per_tile]`` of it (see
:mod:`terrain_soil.core.grid_layout`). Reading a row applies the lazy relaxation
toward the plastic density with the deformation time constant of the element's
soil: ``time_constant_s[codes[tile, column]]``, or ``time_constant_s[0]`` for every
element when ``codes`` has no rows (a grid without a terrain-code map).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = [
    'NO_CODES', 'column_densities', 'gather_relaxed', 'hash_insert', 'hash_table',
    'merge_elements', 'relax_flat', 'relax_rows', 'scatter_rows', 'stencil_elements',
]

#: The ``codes`` of a grid without a terrain-code map: one time constant for all.
NO_CODES = np.zeros((0, 1), dtype=np.uint8)
NO_CODES.flags.writeable = False


@numba.njit(cache=True, nogil=True, inline='always')
def hash_table(n):  # pragma: no cover - compiled
    """
    Return ``(bits, slots, slot_mask)``: an empty open-addressing set for ``n`` entries.

    ``slots`` holds -1 in each of its ``2**bits`` places, the least power of two that is
    at least twice ``n``, so that probes stay short; :func:`hash_insert` fills it.
    """
    bits = 1
    while (1 << bits) < 2 * n:
        bits += 1
    return bits, np.full(1 << bits, -1, dtype=np.int64), (1 << bits) - 1


@numba.njit(cache=True, nogil=True, inline='always')
def hash_insert(  # pragma: no cover - compiled
    e, p, bits, slots, slot_mask, unique_elem, first, inverse, count
):
    """
    Take entry ``p`` naming element ``e`` into the open-addressing set; the new count.

    Fibonacci hashing with linear probing: a new element gets the next distinct
    position (``unique_elem``, ``first``), every entry its distinct position (``inverse``).
    """
    h = ((e * -7046029254386353131) >> (64 - bits)) & slot_mask
    while True:
        u = slots[h]
        if u < 0:
            slots[h] = count
            unique_elem[count] = e
            first[count] = p
            inverse[p] = count
            return count + 1
        if unique_elem[u] == e:
            inverse[p] = u
            return count
        h = (h + 1) & slot_mask


@numba.njit(
    'int64(int64[:], int64[:], int64[:, :], int64[:, :], int64[:, :], int64[:, :], int64[:], '
    'int64, int64[:], int64[:], int64, int64[:], int64, int64[:], int64[:], int64[:])',
    cache=True,
    nogil=True,
)
def stencil_elements(
    cell_x,
    cell_y,
    level,
    dx,
    dy,
    layer,
    table,
    span,
    tile_x0,
    tile_y0,
    shift,
    layer_offset,
    per_tile,
    unique_elem,
    first,
    inverse,
):  # pragma: no cover - compiled
    """
    Element index of every stencil entry and the distinct ones among them.

    Index bookkeeping only (see :meth:`SoilGrid.stencil_elements`), compiled
    because it is a few integer operations per entry that NumPy would spend
    a dozen array passes on. The distinct elements are found with a small
    open-addressing hash table (twice the entries, a power of two), which stays
    in cache where a table over the whole pool would not.
    """
    mask = (1 << shift) - 1
    n_entries = dx.size
    bits, slots, slot_mask = hash_table(n_entries)
    count = 0
    p = 0
    rows, width = dx.shape
    for r in range(rows):
        cx0 = cell_x[r]
        cy0 = cell_y[r]
        base = r * span * span
        for j in range(width):
            lv = level[r, j]
            # A coarse layer's element lives at its cell's first (anchor) column.
            cx = ((cx0 >> lv) + dx[r, j]) << lv
            cy = ((cy0 >> lv) + dy[r, j]) << lv
            tile = table[base + ((cx >> shift) - tile_x0[r]) * span + ((cy >> shift) - tile_y0[r])]
            # Its own cells only: row-major in the layer's cells, after the layers above.
            e = (
                tile * per_tile
                + layer_offset[layer[r, j]]
                + (((cy & mask) >> lv) << (shift - lv))
                + ((cx & mask) >> lv)
            )
            count = hash_insert(e, p, bits, slots, slot_mask, unique_elem, first, inverse, count)
            p += 1
    return count


@numba.njit('float64(float64, float64, float64, float64, float64)', cache=True, nogil=True)
def _relaxed_density(density, plastic, last_update_s, now_s, time_constant_s):  # pragma: no cover
    """Density after relaxing at zero stress from ``last_update_s`` to ``now_s``."""
    return plastic + (density - plastic) * math.exp((last_update_s - now_s) / time_constant_s)


@numba.njit(cache=True, nogil=True)
def _element_time_constants(
    index, time_constant_s, codes, per_tile, element_column
):  # pragma: no cover - compiled
    """Time constant of the elements ``index`` (flat state rows) by their code [s]."""
    out = np.empty(index.shape[0])
    for i in range(index.shape[0]):
        e = index[i]
        tile = e // per_tile
        out[i] = time_constant_s[codes[tile, element_column[e - tile * per_tile]]]
    return out


@numba.njit(cache=True, nogil=True)
def gather_relaxed(
    rows, index, now_s, time_constant_s, codes, per_tile, element_column, density, plastic,
    max_stress,
):  # pragma: no cover - compiled
    """Copy the rows ``index`` into the three outputs, the density relaxed to ``now_s``."""
    if codes.shape[0] == 0:
        tau = time_constant_s[0]
        for i in range(index.shape[0]):
            row = rows[index[i]]
            density[i] = _relaxed_density(row[0], row[1], row[3], now_s, tau)
            plastic[i] = row[1]
            max_stress[i] = row[2]
        return
    taus = _element_time_constants(index, time_constant_s, codes, per_tile, element_column)
    for i in range(index.shape[0]):
        row = rows[index[i]]
        density[i] = _relaxed_density(row[0], row[1], row[3], now_s, taus[i])
        plastic[i] = row[1]
        max_stress[i] = row[2]


@numba.njit(
    'void(float64[:, :], int64[:], float64[:], float64[:], float64[:], float64)',
    cache=True,
    nogil=True,
)
def scatter_rows(rows, index, density, plastic, max_stress, now_s):  # pragma: no cover
    """Write the rows ``index``: their state updated at ``now_s``."""
    for i in range(index.shape[0]):
        row = rows[index[i]]
        row[0] = density[i]
        row[1] = plastic[i]
        row[2] = max_stress[i]
        row[3] = now_s


@numba.njit(cache=True, nogil=True)
def column_densities(
    state, slots, layer_level, layer_offset, shift, now_s, time_constant_s, codes, relax, out
):  # pragma: no cover - compiled
    """
    Fill ``out`` with the density of every column of the tiles ``slots``.

    The tiles are 2**shift columns a side and ``state`` is (tiles, elements, 4);
    ``out`` is (layers, columns): a coarse layer's density is its cell's element's
    (the code of its anchor column), relaxed to ``now_s`` when ``relax``.
    """
    side = 1 << shift
    cells = side * side
    for i in range(slots.shape[0]):
        slot = slots[i]
        base = i * cells
        for k in range(layer_level.shape[0]):
            lv = layer_level[k]
            mask = ~((1 << lv) - 1)
            for cy in range(side):
                anchor_row = (cy & mask) << shift
                row = layer_offset[k] + ((cy >> lv) << (shift - lv))
                for cx in range(side):
                    e = row + (cx >> lv)
                    density = state[slot, e, 0]
                    if relax:
                        tau = time_constant_s[0] if codes.shape[0] == 0 else time_constant_s[
                            codes[slot, anchor_row + (cx & mask)]]
                        density = _relaxed_density(
                            density, state[slot, e, 1], state[slot, e, 3], now_s, tau
                        )
                    out[k, base + (cy << shift) + cx] = density


@numba.njit(cache=True, nogil=True)
def relax_rows(state, slots, now_s, time_constant_s, codes, element_column):  # pragma: no cover
    """Relax every element of the tiles ``slots`` of ``state`` to ``now_s``, updated then."""
    tau = time_constant_s[0]
    for i in range(slots.shape[0]):
        slot = slots[i]
        tile = state[slot]
        for e in range(tile.shape[0]):
            row = tile[e]
            if codes.shape[0] > 0:
                tau = time_constant_s[codes[slot, element_column[e]]]
            row[0] = _relaxed_density(row[0], row[1], row[3], now_s, tau)
            row[3] = now_s


@numba.njit(cache=True, nogil=True)
def relax_flat(
    density, plastic, last_update_s, now_s, time_constant_s, codes, per_tile, element_column
):  # pragma: no cover - compiled
    """
    Relax flat (tiles, elements) density in place to ``now_s``, same bits as rows.

    ``codes`` has a row per tile of the arrays (not of the pool), or none.
    """
    tau = time_constant_s[0]
    for e in range(density.shape[0]):
        if codes.shape[0] > 0:
            tile = e // per_tile
            tau = time_constant_s[codes[tile, element_column[e - tile * per_tile]]]
        density[e] = _relaxed_density(density[e], plastic[e], last_update_s[e], now_s, tau)


@numba.njit('int64(int64[:], int64[:], int64[:], int64[:])', cache=True, nogil=True)
def merge_elements(elements, unique_elem, first, inverse):  # pragma: no cover - compiled
    """
    Find the distinct element indices of ``elements`` in the order first met; their count.

    Fills ``unique_elem`` and ``first`` (the position in ``elements`` naming each distinct
    element first) up to the count, and ``inverse`` (the distinct position of every
    entry): :func:`numpy.unique` with its index and inverse, but unsorted and without a
    sort, by the open-addressing hash of :func:`stencil_elements`.
    """
    n = elements.shape[0]
    bits, slots, slot_mask = hash_table(n)
    count = 0
    for p in range(n):
        count = hash_insert(
            elements[p], p, bits, slots, slot_mask, unique_elem, first, inverse, count
        )
    return count
