"""
Which soil tiles stay in memory: spill the far ones, bring them back, allocate ahead.

A :class:`Residency` keeps the tiles of a soil grid within ``resident_radius_m`` of
some vehicle in memory and the others in a :class:`~terrain_soil.core.tile_store.TileStore`,
so that memory depends on the radius and not on the distance driven. Called once per
tick after the step (:meth:`Residency.maintain`), it does a small bounded share of the
work, so that no tick stalls:

- spill: the resident tiles wait in a queue, oldest first; every ``check_every``
  calls the ``checks_per_call`` x ``check_every`` oldest are looked at (one numpy
  pass), those farther than the radius from every vehicle are exported, handed to
  the store (written on its thread) and released, at most ``tiles_per_call`` a call,
  and the near ones go to the back of the queue;
- bring back: a scan, started when a vehicle has moved ``rescan_m`` and done a piece
  a call, finds the spilled tiles within the radius less ``margin_m`` (the gap keeps
  a tile at the edge from going back and forth; the spilled tiles are kept by squares
  of a few tiles, so that a scan looks only at those near the vehicles) and has them
  read on the store's thread (prefetch); later calls restore those that are ready,
  bit for bit, at most ``tiles_per_call`` a call;
- allocate ahead: the same scan finds, nearest first, the tiles the vehicles reach
  within ``lookahead_s`` at their velocity (plus ``reach_m`` for the wheels' and the
  stencils' extent); they are allocated with ``grid.tile_slot``
  ``allocate_per_call`` a call, so that the step finds them on a straight drive
  (spilled ones among them are prefetched).

When the step needs a spilled tile before its prefetch came back, the grid asks
:meth:`Residency.missing_tile` (installed as ``grid.on_missing_tile``): a grid whose
``tile_slot`` calls ``on_missing_tile(key)`` for a key it does not hold, and restores
the arrays it returns instead of undisturbed soil, never loses a spilled tile.
:meth:`Residency.ensure` does the same for a list of keys before a step.

The grid must offer ``export_tile(key)``, ``release_tile(key)``,
``restore_tile(key, arrays)`` (raising ValueError for a resident key),
``tile_slot(tile_x, tile_y)``, ``allocated_keys()``, ``n_tiles`` (the number of
allocated keys: tiles the step allocated itself are looked up when it changes),
``tile_cells`` and ``resolution_m``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator, Sequence
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.tile_store import grid_signature, TileStore, TileStoreError

__all__ = ['Residency']

Key = tuple[int, int]
#: Column of the last update time in an exported tile's ``state`` rows (SoilGrid.export_tile).
LAST_UPDATE = 3
#: Spilled tiles x points a scan's piece looks at [-].
PIECE_POINTS = 512
#: Points closer than this to a group's box join it (a vehicle's wheels) [m].
GROUP_M = 8.0
#: Straight pieces of the paths ahead whose swept boxes are allocated [-].
SEGMENTS = 4
#: Side of the squares the spilled tiles are kept by, at most [tiles].
BUCKET_TILES = 8
#: Work of a scan's piece and of a check of the oldest tiles, in tiles moved [-].
PIECE_UNITS = 4
CHECK_UNITS = 3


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
    tiles_per_call : int, default 1
        Tiles spilled, and tiles restored, at most per :meth:`maintain` [-]. At 10 m/s
        a Stryker leaves about 25 tiles a second, so 1 a call at 200 Hz keeps up with
        8 times that.
    allocate_per_call : int, default 2
        Tiles allocated ahead at most per :meth:`maintain` [-].
    checks_per_call : int, default 16
        Resident tiles (the oldest) whose distance is checked per :meth:`maintain`, on
        average [-].
    check_every : int, default 4
        The distances are checked every this many calls, for all those calls at once
        (one array pass costs little more than a few) [-].
    work_per_call : int, default 4
        What one :meth:`maintain` does at most, in tiles moved (spilled, restored,
        allocated; about 0.03 ms each), a scan's piece counting four and a check
        three; the first thing of a call always runs, so that each call makes progress
        [-].
    lookahead_s : float, default 3.0
        Allocate the tiles the vehicles reach within this time [s].
    reach_m : float, default 5.0
        Distance from a vehicle's reference point to the farthest soil its wheels'
        stencils touch (half the wheelbase, and more, plus the stencil reach) [m].
    margin_m : float, optional
        Spilled tiles come back within ``resident_radius_m - margin_m``; default two
        tile sides [m].
    rescan_m : float, optional
        A scan for the tiles to bring back and to allocate starts when a vehicle
        moved this far since the last one started; default one tile [m].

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
        tiles_per_call: int = 1,
        allocate_per_call: int = 2,
        checks_per_call: int = 16,
        check_every: int = 4,
        work_per_call: int = 4,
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
        self.checks_per_call = max(1, int(checks_per_call))
        self.check_every = max(1, int(check_every))
        self.work_per_call = max(1, int(work_per_call))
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
        # The points and velocities of the last call, which the scan's pieces use.
        self._xy = np.zeros((0, 2))
        self._velocity = np.zeros((0, 2))
        # Where the last scan started, and the scan under way (a piece a call).
        self._scan_xy: NDArray | None = None
        self._job: Iterator[bool] | None = None
        self._allocate: deque[Key] = deque()
        self._queued: set[Key] = set()
        self._wanted: set[Key] = set()
        # The resident tiles, and the same in the order their distance is checked:
        # oldest first; a key no longer resident is dropped when it comes up.
        self._resident: set[Key] = set()
        self._order: deque[Key] = deque()
        # Resident tiles found far at the last check, to spill (taken from the queue).
        self._far: deque[Key] = deque()
        self._since_check = self.check_every  # check at the first call
        self._sync()
        # Rests of the soil (shift_last_update) since the start, and how many of them
        # each spilled tile has had: the others are applied when it comes back.
        self._gaps_s: list[float] = []
        self._epoch: dict[Key, int] = {}
        # The spilled tiles by squares of a few tiles, so that a scan looks only at
        # those in squares within the bring-back distance (a batch of tiles a call).
        self._bucket_tiles = max(1, min(BUCKET_TILES, int(self.resident_radius_m // self.tile_m)))
        self._buckets: dict[Key, set[Key]] = {}
        grid.on_missing_tile = self.missing_tile

    # --- geometry ---------------------------------------------------------------
    def _distance_m(self, keys: NDArray, xy_m: NDArray, size_m: float | None = None) -> NDArray:
        """Distance from the nearest point of each square (a tile) to the nearest point [m]."""
        if len(keys) == 0:
            return np.zeros(0)
        size = self.tile_m if size_m is None else size_m
        centre = (keys + 0.5) * size
        gap = np.maximum(np.abs(centre[:, None, :] - xy_m[None, :, :]) - 0.5 * size, 0.0)
        return np.sqrt((gap * gap).sum(axis=2)).min(axis=1)

    @staticmethod
    def _groups(xy_m: NDArray) -> list[NDArray]:
        """Split the points into groups less than ``GROUP_M`` apart (a vehicle's wheels)."""
        groups: list[list[int]] = []
        boxes: list[list[float]] = []
        for i, (x, y) in enumerate(xy_m.tolist()):
            for group, box in zip(groups, boxes):
                if (
                    box[0] - GROUP_M <= x <= box[2] + GROUP_M
                    and box[1] - GROUP_M <= y <= box[3] + GROUP_M
                ):
                    group.append(i)
                    box[:] = min(box[0], x), min(box[1], y), max(box[2], x), max(box[3], y)
                    break
            else:
                groups.append([i])
                boxes.append([x, y, x, y])
        return [np.array(g, dtype=np.intp) for g in groups]

    def _ahead(self, xy_m: NDArray, velocity_m_s: NDArray, groups: list[NDArray]) -> list[Key]:
        """
        Return the tiles within ``reach_m`` of the paths over ``lookahead_s``, nearest first.

        Each group of points (a vehicle's wheels) sweeps its box along the path in
        ``SEGMENTS`` straight pieces: every tile of a piece's swept box, widened by the
        reach, is taken (along an axis that is the tiles a point's path touches; on a
        diagonal a few more).
        """
        size, reach = self.tile_m, self.reach_m
        fraction = np.linspace(0.0, 1.0, SEGMENTS + 1)
        # (fractions, points, 2): every point's path.
        path = xy_m[None] + fraction[:, None, None] * (velocity_m_s[None] * self.lookahead_s)
        if len(groups) == 1:
            lows, highs = [path.min(axis=1).tolist()], [path.max(axis=1).tolist()]
        else:
            lows = [path[:, g].min(axis=1).tolist() for g in groups]
            highs = [path[:, g].max(axis=1).tolist() for g in groups]
        vx, vy = velocity_m_s.mean(axis=0).tolist() if len(velocity_m_s) else (0.0, 0.0)
        x_first, ascending = abs(vx) >= abs(vy), (vx >= 0.0, vy >= 0.0)
        keys: dict[Key, None] = {}
        for s in range(SEGMENTS):  # the nearest pieces first
            for low, high in zip(lows, highs):
                x0 = math.floor((min(low[s][0], low[s + 1][0]) - reach) / size)
                y0 = math.floor((min(low[s][1], low[s + 1][1]) - reach) / size)
                x1 = math.floor((max(high[s][0], high[s + 1][0]) + reach) / size)
                y1 = math.floor((max(high[s][1], high[s + 1][1]) + reach) / size)
                # From the vehicle's side on: about the nearest tiles first.
                xs = range(x0, x1 + 1) if ascending[0] else range(x1, x0 - 1, -1)
                ys = range(y0, y1 + 1) if ascending[1] else range(y1, y0 - 1, -1)
                if x_first:
                    keys.update(dict.fromkeys((x, y) for x in xs for y in ys))
                else:
                    keys.update(dict.fromkeys((x, y) for y in ys for x in xs))
        return list(keys)

    def _buckets_near(self, xy: NDArray, groups: list[NDArray]) -> list[Key]:
        """Return the squares of spilled tiles within the bring-back distance, nearest first."""
        size = self._bucket_tiles * self.tile_m
        within = self.resident_radius_m - self.margin_m
        buckets = self._buckets
        present: set[Key] = set()
        for g in groups:
            points = xy[g]
            x0, y0 = np.floor((points.min(axis=0) - within) / size).astype(int).tolist()
            x1, y1 = np.floor((points.max(axis=0) + within) / size).astype(int).tolist()
            present.update(
                (bx, by)
                for bx in range(x0, x1 + 1)
                for by in range(y0, y1 + 1)
                if (bx, by) in buckets
            )
        if not present:
            return []
        keys = list(present)
        distance = self._distance_m(np.array(keys, dtype=np.int64), xy, size)
        order = np.argsort(distance, kind='stable')
        return [keys[i] for i in order.tolist() if distance[i] < within]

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
        if len(xy):
            self._xy, self._velocity = xy, velocity
            if self.grid.n_tiles != len(self._resident):
                self._sync()  # the step allocated tiles of its own
            if self._job is None and (
                self._scan_xy is None or self._scan_xy.shape != xy.shape
                or np.hypot(*(xy - self._scan_xy).T).max() >= self.rescan_m
            ):
                self._scan_xy = xy.copy()
                self._job = self._scan()
            # The call's work, in units of about one tile moved (a scan's piece four,
            # a check of the oldest tiles three); the first thing always runs.
            left = self.work_per_call - self._restore_ready(self.work_per_call)
            if self._job is not None and (left >= PIECE_UNITS or left == self.work_per_call):
                left -= PIECE_UNITS
                if next(self._job, None) is None:
                    self._job = None
            left -= self._allocate_some(max(left, 0))
            if self.spilling:
                self._since_check += 1
                if self._since_check >= self.check_every and (
                    left >= CHECK_UNITS or left == self.work_per_call
                    or self._since_check >= 4 * self.check_every
                ):
                    self._check(xy)
                    self._since_check = 0
                    left -= CHECK_UNITS
                try:
                    self._spill_some(max(left, 0))
                except TileStoreError as err:
                    error = error or err
                    self._stop_spilling()
        if error is not None:
            self.error = error
            raise error

    def _stop_spilling(self) -> None:
        self.spilling = False
        self._order.extend(self._far)  # so that a clear() or a sync finds them
        self._far.clear()

    def _collect_failures(self) -> TileStoreError | None:
        """Put tiles whose write failed back into the grid; return the store's error."""
        for key, arrays in self.store.take_failed().items():
            self._restore(key, arrays)
            self.counts['failed'] += 1
        error = self.store.pop_error()
        if error is not None:
            self._stop_spilling()
        return error

    def _sync(self) -> None:
        """Take the grid's allocated tiles as the resident ones; new ones join the queue."""
        keys = self.grid.allocated_keys()
        known = self._resident
        self._order.extend(k for k in keys if k not in known)
        self._resident = set(keys)

    def _now_resident(self, key: Key) -> None:
        if key not in self._resident:
            self._resident.add(key)
            self._order.append(key)

    def _scan(self) -> Iterator[bool]:
        """
        Find the tiles to allocate ahead and the spilled ones to bring back, a piece a call.

        Each piece reads the points and velocities of the call it runs in, and does a
        bounded amount of work: the tiles ahead (swept boxes), the squares of spilled
        tiles within the bring-back distance, then their tiles, a batch at a time.
        """
        self._allocate.clear()
        self._queued.clear()
        groups = self._groups(self._xy)
        ahead = self._ahead(self._xy, self._velocity, groups)
        resident, queued = self._resident, self._queued
        fresh = [k for k in ahead if k not in resident and k not in queued]
        if fresh:
            held = set(self.store.held(fresh))
            self._want([k for k in fresh if k in held and k not in self._wanted])
            for key in fresh:
                if key not in held:
                    self._allocate.append(key)
                    queued.add(key)
        yield True
        buckets = self._buckets_near(self._xy, self._groups(self._xy))
        if not buckets:
            return
        yield True
        batch_tiles = max(16, PIECE_POINTS // max(1, len(self._xy)))
        for bucket in buckets:
            tiles = list(self._buckets.get(bucket, ()))
            for first in range(0, len(tiles), batch_tiles):
                self._want_near(tiles[first:first + batch_tiles])
                yield True

    def _want(self, keys: list[Key]) -> None:
        """Have these spilled tiles read on the store's thread, to be restored when ready."""
        if keys:
            self._wanted.update(keys)
            self.store.prefetch(keys)

    def _want_near(self, keys: list[Key]) -> None:
        """Want those of these spilled tiles within the bring-back distance."""
        if not keys:
            return
        near = self._distance_m(np.array(keys, dtype=np.int64), self._xy) < (
            self.resident_radius_m - self.margin_m
        )
        wanted = self._wanted
        self._want([keys[i] for i in np.flatnonzero(near).tolist() if keys[i] not in wanted])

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
        self._apply_rests(arrays, epoch)
        return arrays

    def _apply_rests(self, arrays: dict[str, NDArray], epoch: int) -> None:
        """Apply, in place and in order, the rests since ``epoch`` to a tile's last updates."""
        if epoch < len(self._gaps_s):
            last_update = arrays['state'][..., LAST_UPDATE]
            for gap_s in self._gaps_s[epoch:]:
                last_update -= gap_s

    def _bucket(self, key: Key) -> Key:
        return (key[0] // self._bucket_tiles, key[1] // self._bucket_tiles)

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
        self._now_resident(key)

    def _restore_ready(self, units: int) -> int:
        """Restore the wanted tiles whose prefetch is done, a few; return how many."""
        if not self._wanted:
            return 0
        done, limit = 0, min(units, self.tiles_per_call)
        for key in self.store.ready_keys():
            if done == limit:
                break
            if key not in self._wanted:
                continue
            self._restore(key, self.store.take(key))
            self._wanted.discard(key)
            self.counts['restored'] += 1
            done += 1
        return done

    def _spill_some(self, units: int) -> int:
        """Spill a few of the tiles the checks found far; return how many."""
        far, resident = self._far, self._resident
        done, limit = 0, min(units, self.tiles_per_call)
        while far and done < limit and not self.store.full:
            key = far.popleft()
            if key not in resident:
                continue
            try:
                put = self.store.put(key, self.grid.export_tile(key), block=False)
            except TileStoreError:
                far.appendleft(key)
                raise
            if not put:
                far.appendleft(key)
                break
            self.grid.release_tile(key)
            resident.discard(key)
            self._epoch[key] = len(self._gaps_s)
            self._buckets.setdefault(self._bucket(key), set()).add(key)
            self.counts['spilled'] += 1
            done += 1
        return done

    def _check(self, xy: NDArray) -> None:
        """Move the far ones of the oldest resident tiles to the spill queue, the rest back."""
        order, resident, far = self._order, self._resident, self._far
        batch: list[Key] = []
        limit = self.checks_per_call * self.check_every
        seen = set(far)
        while order and len(batch) < limit:
            key = order.popleft()
            if key in resident and key not in seen:
                batch.append(key)
                seen.add(key)
        if not batch:
            return
        distance = self._distance_m(np.array(batch, dtype=np.int64), xy)
        for key, beyond in zip(batch, (distance > self.resident_radius_m).tolist()):
            (far if beyond else order).append(key)

    def _allocate_some(self, units: int) -> int:
        """Allocate a few of the tiles ahead; return how many."""
        done, limit = 0, min(units, self.allocate_per_call)
        while self._allocate and done < limit:
            key = self._allocate.popleft()
            self._queued.discard(key)
            if key in self._resident:
                continue
            if key in self.store:
                self.ensure([key])
            else:
                self.grid.tile_slot(*key)
                self._now_resident(key)
                self.counts['allocated'] += 1
            done += 1
        return done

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
        self._now_resident(key)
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
        yield from self.spilled_tiles(resident)

    def spilled_tiles(
        self, resident: set[Key] | None = None, *, unreadable: list[Key] | None = None
    ) -> Iterator[tuple[Key, dict[str, NDArray]]]:
        """
        Yield the spilled tiles only: (key, arrays), read one at a time, the grid unchanged.

        Copies, with the rests they missed, as :meth:`all_tiles` yields them; ``resident``
        is the set of the grid's allocated keys when the caller has it already. With an
        ``unreadable`` list, a tile whose file does not read back is appended to it and
        skipped; without, its TileStoreError is raised.
        """
        if resident is None:
            resident = set(map(tuple, self.grid.allocated_keys()))
        for key in sorted(self.store.keys()):
            if key not in resident:
                try:
                    stored = self.store.get(key)
                except TileStoreError:
                    if unreadable is None:
                        raise
                    unreadable.append(key)
                    continue
                arrays = {k: np.array(a, copy=True) for k, a in stored.items()}
                self._apply_rests(arrays, self._epoch.get(key, len(self._gaps_s)))
                yield key, arrays

    def restore_all(self) -> int:
        """Bring every spilled tile back into the grid; return how many."""
        return self.ensure(self.store.keys())

    def clear(self) -> None:
        """Forget the spilled tiles (after the grid was reset or loaded)."""
        self.store.clear()
        self._job = None
        self._allocate.clear()
        self._queued.clear()
        self._wanted.clear()
        self._epoch.clear()
        self._buckets.clear()
        self._gaps_s.clear()
        self._scan_xy = None
        self._resident = set()
        self._order.clear()
        self._far.clear()
        self._sync()

    def close(self) -> None:
        """Close the store (its files are removed); the grid keeps its resident tiles."""
        self.store.close()
