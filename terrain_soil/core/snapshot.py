"""
Copy-on-write snapshots of the soil grid: a save that does not stop the loop.

Copying a large soil state at once stalls whoever holds the grid (a 2 km drive at
5 cm is about 1 GiB: 0.7-2.5 s). :meth:`SoilGrid.begin_snapshot` instead records
the moment (the tiles allocated, their keys, the model time) in a few
microseconds; from then on the grid copies a tile into the snapshot just before
it first writes it (:meth:`PendingSnapshot.capture`), and
:meth:`PendingSnapshot.collect` copies the tiles nobody has written yet in small
chunks, each under the caller's lock, so that the loop waits at most one chunk
copy at a time. The result is the state of the moment the snapshot began, bit
for bit, with the elements' last-update times. A tile released from the grid
while a snapshot is pending (:meth:`SoilGrid.release_tile`) is copied first.

The copies are of the grid's elements (a coarse layer's own cells only); the
saved state spreads them over every (layer, column) as the file holds them
(:meth:`terrain_soil.core.grid_layout.TileLayout.to_columns`).
"""

from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass
import time
from typing import Any, TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.soil_state import SoilState

if TYPE_CHECKING:  # pragma: no cover - typing only
    from terrain_soil.core.grid import SoilGrid

__all__ = ['COLLECT_CHUNK_TILES', 'PendingModelSnapshot', 'PendingSnapshot', 'PreparedState']

#: Tiles copied per chunk by :meth:`PendingSnapshot.collect`: 16 tiles of the default grid
#: are 1.8 MiB, under a millisecond of copying under the caller's lock.
COLLECT_CHUNK_TILES = 16
# Pause between two chunks, so that the loop gets the lock [s].
_PAUSE_S = 1e-3


class PendingSnapshot:
    """
    The soil grid as it was when the snapshot began, filled in as it is collected.

    Made by :meth:`SoilGrid.begin_snapshot`; the grid captures the tiles it is about
    to write, :meth:`collect` the rest.

    Parameters
    ----------
    grid : SoilGrid
        The grid (it registers the snapshot).
    now_s : float
        Model time of the moment [s].

    """

    def __init__(self, grid: SoilGrid, now_s: float) -> None:
        self._grid = grid
        self.now_s = float(now_s)
        #: The grid's slots of the tiles of the moment, in the order of the state's tiles.
        self.slots = np.array(grid.resident_slots())
        self.n_tiles = len(self.slots)
        self.signature = grid.signature
        self.tile_keys = grid.tile_keys_array()
        # Position in the snapshot of every grid slot (-1: not in it).
        self._position = np.full(int(self.slots.max()) + 1 if self.n_tiles else 0, -1, np.int64)
        self._position[self.slots] = np.arange(self.n_tiles)
        shape = (self.n_tiles, grid.elements_per_tile)
        # Density, plastic density, max stress, last update: untouched memory until copied.
        self._fields = [np.empty(shape) for _ in range(4)]
        self._captured = np.zeros(self.n_tiles, dtype=bool)
        self.done = self.n_tiles == 0

    def capture(self, slots: NDArray | None = None) -> None:
        """
        Copy tiles that are about to change (all when ``slots`` is None) if not yet copied.

        Called by the grid, by whoever holds it, before it writes the tiles of these
        slots (slots that were not allocated when the snapshot began are skipped).
        """
        if self.done:
            return
        if slots is None:
            positions = np.arange(self.n_tiles)
        else:
            slots = np.asarray(slots, dtype=np.int64)
            positions = self._position[slots[slots < len(self._position)]]
            positions = positions[positions >= 0]
        self._capture_positions(positions)

    def _capture_positions(self, positions: NDArray) -> None:
        positions = positions[~self._captured[positions]]
        if len(positions):
            state = self._grid.state
            slots = self.slots[positions]
            for k in range(4):
                self._fields[k][positions] = state[slots, :, k]
            self._captured[positions] = True

    def collect(self, lock: Any = None, chunk_tiles: int = COLLECT_CHUNK_TILES) -> SoilState:
        """
        Copy the tiles not yet copied, ``chunk_tiles`` at a time under ``lock``; the soil state.

        The copying is :meth:`collect_elements`'s.

        Parameters
        ----------
        lock : context manager, optional
            Held while each chunk is copied (the lock the loop holds while it steps);
            none when the caller owns the grid alone.
        chunk_tiles : int, default COLLECT_CHUNK_TILES
            Tiles per chunk.

        Returns
        -------
        SoilState
            Soil only (no model part): the elements as they were, with their
            last-update times, so that a grid restored from it goes on bit for bit.

        """
        return self.state_of(*self.collect_elements(lock, chunk_tiles))

    def collect_elements(
        self, lock: Any = None, chunk_tiles: int = COLLECT_CHUNK_TILES
    ) -> list[NDArray]:
        """
        Copy the tiles not yet copied (see :meth:`collect`); the copies of the elements.

        Returns
        -------
        list of numpy.ndarray
            (tiles, elements per tile) density, plastic density, max stress and last
            update, the snapshot's own arrays.

        """
        guard = contextlib.nullcontext() if lock is None else lock
        try:
            for start in range(0, self.n_tiles, max(1, int(chunk_tiles))):
                with guard:
                    self._capture_positions(
                        np.arange(start, min(start + chunk_tiles, self.n_tiles))
                    )
                if lock is not None:
                    # A lock is not fair: without a pause this thread would take it again
                    # at once, and the loop waiting for it would wait for every chunk.
                    time.sleep(_PAUSE_S)
        finally:
            with guard:
                self.release()
        return self._fields

    def state_of(
        self, density: NDArray, plastic: NDArray, max_stress: NDArray, last_update: NDArray
    ) -> SoilState:
        """Return the soil state of (tiles, elements) arrays: every (layer, column) of a tile."""
        columns = self._grid.layout.to_columns
        return SoilState(
            signature=self.signature,
            tile_keys=self.tile_keys,
            density_kg_m3=columns(density),
            plastic_density_kg_m3=columns(plastic),
            max_stress_pa=columns(max_stress),
            last_update_s=columns(last_update),
        )

    def release(self) -> None:
        """Stop capturing (the grid forgets the snapshot); what was not copied is lost."""
        self.done = True
        self._grid.forget_snapshot(self)


class PendingModelSnapshot:
    """
    A model save in progress: the model part copied at once, the soil pending.

    Made by :meth:`TerrainModel.begin_snapshot`.

    Parameters
    ----------
    soil : PendingSnapshot
        The grid's snapshot of the same moment.
    model_part : dict
        ``time_s``, ``wheel_names``, ``energy_j``, ``sinkage_m``, ``force_x_n``,
        ``force_y_n`` (copies), the :class:`SoilState` fields of the model.

    """

    def __init__(self, soil: PendingSnapshot, model_part: dict[str, Any]) -> None:
        self.soil = soil
        self.model_part = model_part

    @property
    def time_s(self) -> float:
        """Model time of the moment [s]."""
        return float(self.model_part['time_s'])

    def collect(self, lock: Any = None, chunk_tiles: int = COLLECT_CHUNK_TILES) -> SoilState:
        """Collect the soil (see :meth:`PendingSnapshot.collect`); the whole saved state."""
        return dataclasses.replace(self.soil.collect(lock, chunk_tiles), **self.model_part)


@dataclass(frozen=True)
class PreparedState:
    """A checked saved state and the grid built from it, ready to be swapped in."""

    state: SoilState
    grid: SoilGrid
