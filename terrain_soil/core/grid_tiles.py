"""
The slots of the soil grid's tile pool: which tile is where, and tiles in and out.

:class:`TilePool` is the part of :class:`terrain_soil.core.grid.SoilGrid` that maps
tile keys to pool slots. A tile can be copied out (:meth:`TilePool.export_tile`),
forgotten (:meth:`TilePool.release_tile`: its slot goes to a free list, which the
next tile allocated takes, the lowest first, before the pool grows) and put back bit
for bit (:meth:`TilePool.restore_tile`), so that a store can keep the tiles far from
every vehicle (:mod:`terrain_soil.core.residency`). The grid iterates the resident
slots (:meth:`TilePool.resident_slots`), in increasing order: without releases they
are 0, 1, ... in the order the tiles were allocated.
"""

from __future__ import annotations

import heapq
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ['TilePool']


class TilePool:
    """
    Slot bookkeeping of the grid's tiles (a mixin of :class:`SoilGrid`).

    The grid provides ``state``, ``code_index``, ``_grow``, ``_before_write``, the
    caches ``_table_key``, ``_table``, ``_blocks`` (the slots of a block of tiles) and
    ``_tile_blocks`` (the cached blocks that hold each tile), ``generation`` (bumped by
    every release) and ``table_generation`` (bumped when the tile table is dropped).
    """

    #: Called by ``tile_slot`` with the key of a tile it does not hold; the arrays it
    #: returns (:meth:`export_tile`'s) are restored instead of undisturbed soil, None
    #: gives undisturbed soil (a store of spilled tiles installs it).
    on_missing_tile: Any = None
    #: The :class:`~terrain_soil.core.residency.Residency` that spills and restores this
    #: grid's tiles (:func:`terrain_soil.core.spill.attach_residency`), or None.
    residency: Any = None

    def _forget_tiles(self) -> None:
        """Make every slot free: no tile allocated."""
        self._slots: dict[tuple[int, int], int] = {}
        # Key of every slot used so far (None: free), and the free slots as a heap.
        self._slot_keys: list[tuple[int, int] | None] = []
        self._free: list[int] = []
        self._resident: NDArray | None = None

    def resident_slots(self) -> NDArray:
        """Return the slots of the allocated tiles, increasing (int64, read-only)."""
        if self._resident is None:
            slots = np.array(sorted(self._slots.values()), dtype=np.int64)
            slots.flags.writeable = False
            self._resident = slots
        return self._resident

    def allocated_keys(self) -> list[tuple[int, int]]:
        """Return the (tile_x, tile_y) of the allocated tiles, in slot order."""
        return [self._slot_keys[s] for s in self.resident_slots().tolist()]

    def _take_slot(self, key: tuple[int, int]) -> int:
        """Give ``key`` a slot: a free one (the lowest) before growing the pool."""
        if self._free:
            slot = heapq.heappop(self._free)
        else:
            slot = len(self._slot_keys)
            if slot == self.state.shape[0]:
                self._grow()
            self._slot_keys.append(None)
        self._slot_keys[slot] = key
        self._slots[key] = slot
        self._resident = None
        return slot

    # --- tiles in and out of the pool (a store of far tiles) ---------------------------
    def _slot_of(self, key: tuple[int, int]) -> int:
        slot = self._slots.get((int(key[0]), int(key[1])))
        if slot is None:
            raise KeyError(f'tile {tuple(key)} is not allocated; export only allocated tiles')
        return slot

    def export_tile(self, key: tuple[int, int]) -> dict[str, NDArray]:
        """
        Copy what restores one allocated tile bit for bit (see :meth:`restore_tile`).

        Returns
        -------
        dict
            ``state``: (elements per tile, 4) float64 rows (density, plastic density,
            max stress, last update) as stored, not relaxed; with a terrain-code map
            also ``code_index``: (cells per tile,) code index of each column.

        Raises
        ------
        KeyError
            For a tile that is not allocated.

        """
        slot = self._slot_of(key)
        arrays = {'state': self.state[slot].copy()}
        if self.code_index is not None:
            arrays['code_index'] = self.code_index[slot].copy()
        return arrays

    def release_tile(self, key: tuple[int, int]) -> None:
        """
        Forget one allocated tile; its slot is reused by the next tile allocated.

        A pending snapshot copies the tile first, so it still holds the moment it
        began. Element indices handed out before may now be stale (:attr:`generation`).

        Raises
        ------
        KeyError
            For a tile that is not allocated.

        """
        slot = self._slot_of(key)
        self._before_write(np.array([slot], dtype=np.int64))
        del self._slots[self._slot_keys[slot]]
        self._slot_keys[slot] = None
        heapq.heappush(self._free, slot)
        self._resident = None
        self._forget_blocks(key, slot)
        self.generation += 1

    def _forget_blocks(self, key: tuple[int, int], slot: int) -> None:
        """
        Drop the cached tile blocks that hold a released tile, and the table if it names it.

        The other blocks keep their slots (a release moves no other tile), so a release
        far from the wheels costs the next step no rebuild of its tile table.
        """
        for block in self._tile_blocks.pop((int(key[0]), int(key[1])), ()):
            self._blocks.pop(block, None)
        # (The table is padded with slot 0, so releasing slot 0 always drops it.)
        if self._table_key is not None and bool((self._table[0] == slot).any()):
            self._table_key = None
            self.table_generation += 1

    def restore_tile(self, key: tuple[int, int], arrays: dict[str, NDArray]) -> int:
        """
        Put back a tile from :meth:`export_tile`'s arrays, exactly; return its slot.

        Raises
        ------
        ValueError
            For a tile that is allocated already, or arrays of another grid.

        """
        key = (int(key[0]), int(key[1]))
        if key in self._slots:
            raise ValueError(f'tile {key} is allocated already; release it before restoring it')
        state = np.asarray(arrays['state'])
        if state.shape != self.state.shape[1:] or state.dtype != self.state.dtype:
            raise ValueError(
                f'tile {key} has state {state.dtype} {state.shape}, not '
                f'{self.state.dtype} {self.state.shape[1:]}: it was exported from another grid'
            )
        codes = arrays.get('code_index')
        if (codes is None) != (self.code_index is None) or (
            codes is not None and codes.shape != self.code_index.shape[1:]
        ):
            raise ValueError(
                f'tile {key} has no code indices or the wrong ones for this grid: it was '
                'exported from a grid with another terrain-code map'
            )
        slot = self._take_slot(key)
        self.state[slot] = state
        if codes is not None:
            self.code_index[slot] = codes
        return slot
