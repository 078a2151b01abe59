"""
Which soil tiles stay in memory: spill the far ones, bring them back, allocate ahead.

A :class:`Residency` keeps the tiles of a soil grid within ``resident_radius_m`` of
some vehicle in memory and the others in a :class:`~terrain_soil.core.tile_store.TileStore`,
so that memory depends on the radius and not on the distance driven. Called once per
tick after the step (:meth:`Residency.maintain`), it does a bounded amount of work:

- spill: tiles whose nearest point is farther than the radius from every vehicle are
  exported, handed to the store (written on its thread) and released, at most
  ``tiles_per_call`` a call;
- bring back: spilled tiles that come within the radius less ``margin_m`` (the gap
  keeps a tile at the edge from going back and forth) are read on the store's thread
  (prefetch); a later call restores those that are ready, bit for bit;
- allocate ahead: the tiles the vehicles reach within ``lookahead_s`` at their
  velocity (plus ``reach_m`` for the wheels' and the stencils' extent) are allocated
  with ``grid.tile_slot`` a few a call, so that the step finds them on a straight drive.

When the step needs a spilled tile before its prefetch came back, the grid asks
:meth:`Residency.missing_tile` (installed as ``grid.on_missing_tile``): a grid whose
``tile_slot`` calls ``on_missing_tile(key)`` for a key it does not hold, and restores
the arrays it returns instead of undisturbed soil, never loses a spilled tile.
:meth:`Residency.ensure` does the same for a list of keys before a step.

The grid must offer ``export_tile(key)``, ``release_tile(key)``,
``restore_tile(key, arrays)`` (raising ValueError for a resident key),
``tile_slot(tile_x, tile_y)``, ``allocated_keys()``, ``tile_cells`` and ``resolution_m``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.tile_store import grid_signature, TileStore, TileStoreError

__all__ = ['Residency']

Key = tuple[int, int]
#: Column of the last update time in an exported tile's ``state`` rows (SoilGrid.export_tile).
LAST_UPDATE = 3


class Residency:
    """
    Keep a grid's tiles near the vehicles in memory and the others in a tile store.

    Parameters
    ----------
    grid : SoilGrid
        The soil state (see the module docstring for the methods it needs).
    store : TileStore
        Where spilled tiles go; its signature must be the grid's.
    resident_radius_m : float
        Tiles farther than this from every vehicle are spilled [m].
    tiles_per_call : int, default 8
        Tiles spilled, and tiles restored, at most per :meth:`maintain` [-]. Each
        release costs the next step a rebuild of its tile tables (about 0.1 ms), so
        the tiles a scan finds go in one call rather than one a tick.
    allocate_per_call : int, default 2
        Tiles allocated ahead at most per :meth:`maintain` [-].
    lookahead_s : float, default 3.0
        Allocate the tiles the vehicles reach within this time [s].
    reach_m : float, default 5.0
        Distance from a vehicle's reference point to the farthest soil its wheels'
        stencils touch (half the wheelbase, and more, plus the stencil reach) [m].
    margin_m : float, optional
        Spilled tiles come back within ``resident_radius_m - margin_m``; default two
        tile sides [m].
    rescan_m : float, optional
        Tiles are sorted again when a vehicle moved this far; default one tile [m].

    Raises
    ------
    TileStoreError
        For a store of another grid.

    """

    def __init__(
        self,
        grid: Any,
        store: TileStore,
        resident_radius_m: float,
        *,
        tiles_per_call: int = 8,
        allocate_per_call: int = 2,
        lookahead_s: float = 3.0,
        reach_m: float = 5.0,
        margin_m: float | None = None,
        rescan_m: float | None = None,
    ) -> None:
        if store.signature != TileStore.normal_signature(grid_signature(grid)):
            raise TileStoreError(
                f'the tile store {store.directory} was opened for another soil grid; '
                'open it with grid_signature(grid)'
            )
        self.grid = grid
        self.store = store
        self.tile_m = grid.tile_cells * grid.resolution_m
        self.resident_radius_m = float(resident_radius_m)
        self.tiles_per_call = max(1, int(tiles_per_call))
        self.allocate_per_call = max(0, int(allocate_per_call))
        self.lookahead_s = float(lookahead_s)
        self.reach_m = float(reach_m)
        self.margin_m = 2.0 * self.tile_m if margin_m is None else float(margin_m)
        self.rescan_m = self.tile_m if rescan_m is None else float(rescan_m)
        if self.resident_radius_m - self.margin_m <= self.reach_m:
            raise ValueError(
                f'resident_radius_m {self.resident_radius_m:g} m must exceed reach_m '
                f'{self.reach_m:g} m plus the margin {self.margin_m:g} m'
            )
        #: Spilling stops after a write error (the tiles stay in memory); reads go on.
        self.spilling = True
        #: The last error :meth:`maintain` raised, or None.
        self.error: TileStoreError | None = None
        #: Counts: tiles spilled, restored (prefetched), ensured (on demand), allocated
        #: ahead, failed writes put back, and restores over a tile the grid had made anew.
        self.counts = dict.fromkeys(
            ('spilled', 'restored', 'ensured', 'allocated', 'failed', 'overwritten'), 0
        )
        self._scan_xy: NDArray | None = None
        self._spill: deque[Key] = deque()
        self._allocate: deque[Key] = deque()
        self._wanted: set[Key] = set()
        self._resident: set[Key] = set(map(tuple, grid.allocated_keys()))
        # Rests of the soil (shift_last_update) since the start, and how many of them
        # each spilled tile has had: the others are applied when it comes back.
        self._gaps_s: list[float] = []
        self._epoch: dict[Key, int] = {}
        # The spilled tiles by squares of about the radius, so that a scan looks only
        # at those near the vehicles, not at every tile of the drive.
        self._bucket_tiles = max(1, int(self.resident_radius_m // self.tile_m))
        self._buckets: dict[Key, set[Key]] = {}
        grid.on_missing_tile = self.missing_tile

    # --- geometry ---------------------------------------------------------------
    def _distance_m(self, keys: NDArray, xy_m: NDArray) -> NDArray:
        """Distance from the nearest point of each tile to the nearest vehicle [m]."""
        if len(keys) == 0:
            return np.zeros(0)
        size = self.tile_m
        centre = (keys + 0.5) * size
        gap = np.maximum(np.abs(centre[:, None, :] - xy_m[None, :, :]) - 0.5 * size, 0.0)
        return np.sqrt((gap * gap).sum(axis=2)).min(axis=1)

    def _ahead(self, xy_m: NDArray, velocity_m_s: NDArray) -> list[Key]:
        """Tiles within ``reach_m`` of each point's path over ``lookahead_s``, nearest first."""
        size, reach = self.tile_m, self.reach_m
        travel = float(np.hypot(*velocity_m_s.T).max(initial=0.0)) * self.lookahead_s
        n = max(1, int(np.ceil(travel / (0.5 * size))) + 1)
        # (samples, points, 2): every point's path, the nearest samples first.
        fraction = np.linspace(0.0, 1.0, n)[:, None, None]
        points = (xy_m[None] + fraction * velocity_m_s[None] * self.lookahead_s).reshape(-1, 2)
        low = np.floor((points - reach) / size).astype(np.int64)
        high = np.floor((points + reach) / size).astype(np.int64)
        span = np.arange(int((high - low).max()) + 1)
        step_x, step_y = np.meshgrid(span, span, indexing='ij')
        kx = low[:, 0, None, None] + step_x
        ky = low[:, 1, None, None] + step_y
        inside = (kx <= high[:, 0, None, None]) & (ky <= high[:, 1, None, None])
        both = np.stack((kx[inside], ky[inside]), axis=1)
        # One int64 per key (tile indices stay far below 2**31) for a fast unique.
        _, first = np.unique((both[:, 0] << 32) + both[:, 1], return_index=True)
        return list(map(tuple, both[np.sort(first)].tolist()))

    # --- the tick -------------------------------------------------------------------
    def maintain(
        self,
        vehicle_xy_m: Sequence[tuple[float, float]],
        velocity_xy_m_s: Sequence[tuple[float, float]],
    ) -> None:
        """
        Do this tick's share of spilling, restoring and allocating ahead.

        Parameters
        ----------
        vehicle_xy_m : sequence of (float, float)
            Each vehicle's reference point in the grid's frame, or better each of its
            wheels' centres (then ``reach_m`` is only the stencils' reach, about 1 m,
            and fewer tiles are allocated ahead) [m].
        velocity_xy_m_s : sequence of (float, float)
            The velocity of each point in the same frame [m/s].

        Raises
        ------
        TileStoreError
            Once, after a write of the store failed: the tiles it held are back in
            the grid and spilling stops; the call did the rest of its work.

        """
        xy = np.asarray(vehicle_xy_m, dtype=float).reshape(-1, 2)
        velocity = np.asarray(velocity_xy_m_s, dtype=float).reshape(-1, 2)
        error = self._collect_failures()
        if self._scan_xy is None or self._scan_xy.shape != xy.shape or (
            np.hypot(*(xy - self._scan_xy).T).max() >= self.rescan_m
        ):
            self._scan(xy, velocity)
        self._restore_ready()
        if self.spilling:
            try:
                self._spill_some(xy)
            except TileStoreError as err:
                error = error or err
                self._stop_spilling()
        self._allocate_some()
        if error is not None:
            self.error = error
            raise error

    def _stop_spilling(self) -> None:
        self.spilling = False
        self._spill.clear()

    def _collect_failures(self) -> TileStoreError | None:
        """Put tiles whose write failed back into the grid; return the store's error."""
        for key, arrays in self.store.take_failed().items():
            self._restore(key, arrays)
            self.counts['failed'] += 1
        error = self.store.pop_error()
        if error is not None:
            self._stop_spilling()
        return error

    def _scan(self, xy: NDArray, velocity: NDArray) -> None:
        """Sort the tiles again: which to spill, which to fetch, which to allocate."""
        self._scan_xy = xy.copy()
        self._resident = set(map(tuple, self.grid.allocated_keys()))
        if self.spilling:
            keys = np.array(sorted(self._resident), dtype=np.int64).reshape(-1, 2)
            distance = self._distance_m(keys, xy)
            far = np.flatnonzero(distance > self.resident_radius_m)
            far = far[np.argsort(-distance[far], kind='stable')]
            self._spill = deque(map(tuple, keys[far].tolist()))
        held = np.array(self._spilled_near(xy), dtype=np.int64).reshape(-1, 2)
        near = held[self._distance_m(held, xy) < self.resident_radius_m - self.margin_m]
        self._wanted = set(map(tuple, near.tolist()))
        ahead = self._ahead(xy, velocity)
        self._wanted.update(self.store.held(ahead))
        self.store.prefetch(self._wanted)
        self._allocate = deque(
            k for k in ahead if k not in self._resident and k not in self._wanted
        )

    def shift_last_update(self, gap_s: float) -> None:
        """
        Let the spilled tiles rest ``gap_s`` too, as ``grid.shift_last_update`` does the others.

        The shift is applied to each spilled tile when it comes back, one rest after
        the other, so its bits are those of a tile that never left [s].
        """
        self._gaps_s.append(float(gap_s))

    def _caught_up(self, key: Key, arrays: dict[str, NDArray]) -> dict[str, NDArray]:
        """Apply the rests a spilled tile missed (in place); forget its epoch."""
        epoch = self._epoch.pop(key, len(self._gaps_s))
        bucket = self._buckets.get(self._bucket(key))
        if bucket is not None:
            bucket.discard(key)
            if not bucket:
                del self._buckets[self._bucket(key)]
        if epoch < len(self._gaps_s):
            last_update = arrays['state'][..., LAST_UPDATE]
            for gap_s in self._gaps_s[epoch:]:
                last_update -= gap_s
        return arrays

    def _bucket(self, key: Key) -> Key:
        return (key[0] // self._bucket_tiles, key[1] // self._bucket_tiles)

    def _spilled_near(self, xy: NDArray) -> list[Key]:
        """Return the spilled tiles of the buckets within the radius of the points."""
        size = self._bucket_tiles * self.tile_m
        low = np.floor((xy.min(axis=0) - self.resident_radius_m) / size).astype(int)
        high = np.floor((xy.max(axis=0) + self.resident_radius_m) / size).astype(int)
        keys: list[Key] = []
        for bx in range(low[0], high[0] + 1):
            for by in range(low[1], high[1] + 1):
                keys.extend(self._buckets.get((bx, by), ()))
        return keys

    def _restore(self, key: Key, arrays: dict[str, NDArray]) -> None:
        """Put a tile back; over a tile the grid made anew (no hook), the stored one wins."""
        arrays = self._caught_up(key, arrays)
        try:
            self.grid.restore_tile(key, arrays)
        except ValueError:
            if key not in set(self.grid.allocated_keys()):
                raise  # arrays of another grid: the manifest's layout check prevents it
            self.grid.release_tile(key)
            self.grid.restore_tile(key, arrays)
            self.counts['overwritten'] += 1
        self._resident.add(key)

    def _restore_ready(self) -> None:
        if not self._wanted:
            return
        done = 0
        for key in self.store.ready_keys():
            if key not in self._wanted:
                continue
            self._restore(key, self.store.take(key))
            self._wanted.discard(key)
            self.counts['restored'] += 1
            done += 1
            if done == self.tiles_per_call:
                break

    def _spill_some(self, xy: NDArray) -> None:
        done = 0
        while self._spill and done < self.tiles_per_call and not self.store.full:
            key = self._spill.popleft()
            if key not in self._resident or self._distance_m(
                np.array([key], dtype=float), xy
            )[0] <= self.resident_radius_m:
                continue
            if not self.store.put(key, self.grid.export_tile(key), block=False):
                self._spill.appendleft(key)
                break
            self.grid.release_tile(key)
            self._resident.discard(key)
            self._epoch[key] = len(self._gaps_s)
            self._buckets.setdefault(self._bucket(key), set()).add(key)
            self.counts['spilled'] += 1
            done += 1

    def _allocate_some(self) -> None:
        done = 0
        while self._allocate and done < self.allocate_per_call:
            key = self._allocate.popleft()
            if key in self._resident:
                continue
            if key in self.store:
                self.ensure([key])
            else:
                self.grid.tile_slot(*key)
                self._resident.add(key)
                self.counts['allocated'] += 1
            done += 1

    # --- correctness fallbacks ------------------------------------------------------
    def missing_tile(self, key: Key) -> dict[str, NDArray] | None:
        """
        Return a spilled tile's arrays for the grid to restore, or None for a new tile.

        The grid's hook (``grid.on_missing_tile``): its ``tile_slot`` calls it for a
        key it does not hold. The store forgets the tile, the grid then holds it.
        """
        key = (int(key[0]), int(key[1]))
        if key not in self.store:
            return None
        arrays = self._caught_up(key, self.store.take(key))
        self._wanted.discard(key)
        self._resident.add(key)
        self.counts['ensured'] += 1
        return arrays

    def ensure(self, keys: Iterable[Key]) -> int:
        """Restore now the spilled tiles among ``keys`` (a step is about to touch them)."""
        done = 0
        for key in keys:
            key = (int(key[0]), int(key[1]))
            if key in self.store:
                self._restore(key, self.store.take(key))
                self._wanted.discard(key)
                self.counts['ensured'] += 1
                done += 1
        return done

    # --- the whole soil -------------------------------------------------------------
    def all_tiles(self) -> Iterator[tuple[Key, dict[str, NDArray]]]:
        """
        Yield every tile of the soil, resident and spilled: (key, arrays).

        Resident tiles are exported (copies); spilled ones are read from the store,
        one at a time (copies, with the rests they missed), so that saving the soil
        needs no more memory than a tile.
        """
        resident = set(map(tuple, self.grid.allocated_keys()))
        for key in sorted(resident):
            yield key, self.grid.export_tile(key)
        for key in sorted(self.store.keys()):
            if key not in resident:
                arrays = {k: np.array(a, copy=True) for k, a in self.store.get(key).items()}
                epoch = self._epoch.get(key, len(self._gaps_s))
                if epoch < len(self._gaps_s):
                    for gap_s in self._gaps_s[epoch:]:
                        arrays['state'][..., LAST_UPDATE] -= gap_s
                yield key, arrays

    def restore_all(self) -> int:
        """Bring every spilled tile back into the grid; return how many."""
        return self.ensure(self.store.keys())

    def clear(self) -> None:
        """Forget the spilled tiles (after the grid was reset or loaded)."""
        self.store.clear()
        self._spill.clear()
        self._allocate.clear()
        self._wanted.clear()
        self._epoch.clear()
        self._buckets.clear()
        self._gaps_s.clear()
        self._scan_xy = None
        self._resident = set(map(tuple, self.grid.allocated_keys()))

    def close(self) -> None:
        """Close the store (its files are removed); the grid keeps its resident tiles."""
        self.store.close()
