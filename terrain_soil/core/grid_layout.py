"""
Where each element of a soil tile is stored: coarse layers keep only their own cells.

A tile of ``2**shift`` x ``2**shift`` columns stores, layer after layer, the elements
of that layer's own cells: layer k of level L has cells ``2**L`` columns wide, so
``cells_per_tile / 4**L`` elements, in row-major order of its cells. The element of
layer k in the cell holding column (cx, cy) of tile ``slot`` has the flat index::

    slot * elements_per_tile + layer_offset[k]
        + ((cy >> L) << (shift - L)) + (cx >> L)

This order is the old full-width layout's (a row per layer of every column, a coarse
element at its cell's anchor column) with the unused rows left out: the map from the
old index to the new one is increasing, so sorting elements gives the same order.

Saved states keep one value per (layer, column) (:mod:`terrain_soil.core.soil_state`):
:meth:`TileLayout.to_columns` spreads a coarse element over its cell's columns and
:meth:`TileLayout.from_columns` reads it back from the cell's anchor column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ['TileLayout']


@dataclass(frozen=True)
class TileLayout:
    """
    The element layout of one tile.

    Parameters
    ----------
    tile_shift : int
        Columns along a tile side are ``2**tile_shift`` [-].
    layer_level : numpy.ndarray
        Coarsening level of every layer: its cells are ``2**level`` columns wide [-].

    Attributes
    ----------
    layer_cells : numpy.ndarray
        Elements of each layer in a tile (int64) [-].
    layer_offset : numpy.ndarray
        Index of each layer's first element within a tile (int64) [-].
    elements_per_tile : int
        Elements of all layers of a tile [-].
    element_layer : numpy.ndarray
        Layer of each element of a tile (int64) [-].
    element_column : numpy.ndarray
        Column within the tile, ``cy * side + cx``, of each element's anchor (int64) [-].
    column_element : numpy.ndarray
        (layers, cells per tile) element within the tile that each column reads (int64).

    """

    tile_shift: int
    layer_level: NDArray

    def __post_init__(self) -> None:
        put = object.__setattr__
        shift = int(self.tile_shift)
        level = np.array(self.layer_level, dtype=np.int64)
        if (level < 0).any() or (level > shift).any():
            raise ValueError(f'layer levels {level.tolist()} do not fit tiles of shift {shift}')
        side = 1 << shift
        cells = np.int64(1) << (2 * (shift - level))
        offset = np.concatenate(([0], np.cumsum(cells)[:-1])).astype(np.int64)
        element_layer = np.repeat(np.arange(len(level), dtype=np.int64), cells)
        element_column = np.empty(int(cells.sum()), dtype=np.int64)
        column_element = np.empty((len(level), side * side), dtype=np.int64)
        cy, cx = np.divmod(np.arange(side * side, dtype=np.int64), side)
        for k, lv in enumerate(level.tolist()):
            cell = np.arange(cells[k], dtype=np.int64)
            row, col = np.divmod(cell, side >> lv)
            element_column[offset[k]:offset[k] + cells[k]] = ((row << lv) << shift) + (col << lv)
            column_element[k] = offset[k] + ((cy >> lv) << (shift - lv)) + (cx >> lv)
        put(self, 'tile_shift', shift)
        put(self, 'layer_level', level)
        put(self, 'layer_cells', cells)
        put(self, 'layer_offset', offset)
        put(self, 'elements_per_tile', int(cells.sum()))
        put(self, 'element_layer', element_layer)
        put(self, 'element_column', element_column)
        put(self, 'column_element', column_element)

    def layer_slice(self, layer: int) -> slice:
        """Return where the elements of ``layer`` are within a tile's elements."""
        start = int(self.layer_offset[layer])
        return slice(start, start + int(self.layer_cells[layer]))

    def to_columns(self, values: NDArray) -> NDArray:
        """Spread (tiles, elements) values over (tiles, layers, columns), a new array."""
        return np.asarray(values)[:, self.column_element]

    def from_columns(self, values: NDArray) -> NDArray:
        """Read (tiles, elements) from (tiles, layers, columns): each cell's anchor column."""
        return np.asarray(values)[:, self.element_layer, self.element_column]
