"""
The tiled soil state: columns of layers on a world-fixed horizontal grid.

Columns are ``resolution_m`` square and hold ``n_layers`` layers (bottoms at
``layer_bottoms_m`` below the undisturbed surface). Each layer element stores
its bulk density, its plastic density, the largest stress it has carried and
the time of its last update. The grid is allocated lazily in square tiles of
``tile_cells`` columns, in one pool that grows by doubling, so memory grows with
the area driven and not with the extent of the world. Cell indices are int64
and positions float64, so UTM-sized coordinates (x ~ 4e5 m, y ~ 3e6 m) lose no
precision.

Deep layers may be coarser: the stress at depth z varies horizontally over a
length of order z, so a layer's cells are 2^level columns wide, the largest
that stays within ``coarsen_depth_ratio`` x its depth. A coarse cell has one
element, shared by all of the cell's columns (its code is the cell's first, anchor,
column's), and a tile stores only its layers' own cells
(:mod:`terrain_soil.core.grid_layout`): 3.625 elements a column, 116 B, at the
defaults, where a full row per layer took 7 (224 B).

Tiles can be taken out of the pool and put back bit for bit (:meth:`SoilGrid.export_tile`,
:meth:`SoilGrid.release_tile`, :meth:`SoilGrid.restore_tile`), so that a store can keep
the tiles far from every vehicle; a released tile's slot is reused before the pool grows.

Each layer keeps its mass: its thickness is ``h0 * rho0 / rho``, so a column's
mass never changes and its compression is the rut depth.

Elements that leave every wheel's reach relax toward their plastic density
with the deformation time constant (the rebound after unloading, at zero
stress). That relaxation is exact and applied lazily, when an element is next
touched or read, so idle soil costs nothing.

With a terrain-code map each column also keeps its code index, set when its tile is
allocated (:mod:`terrain_soil.core.soil_codes`); the code sets the column's undisturbed
density and the time constant of its elements' relaxation. Time constants are given
as one for all or one per code index (``SoilCodes.time_constant_s``).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.grid_kernels import (
    column_densities,
    gather_relaxed,
    NO_CODES,
    relax_flat,
    relax_rows,
    scatter_rows,
    stencil_elements,
)
from terrain_soil.core.grid_layout import TileLayout
from terrain_soil.core.grid_tiles import TilePool
from terrain_soil.core.pool_memory import lazy_zeros
from terrain_soil.core.snapshot import PendingSnapshot
from terrain_soil.core.soil_codes import element_codes, SoilCodes
from terrain_soil.core.soil_state import (
    check_grid_signature,
    SoilState,
    SoilStateError,
    write_soil_state,
)

__all__ = ['SoilGrid', 'SoilStateError']


DENSITY, PLASTIC, MAX_STRESS, LAST_UPDATE = range(4)


class SoilGrid(TilePool):
    """
    Lazily tiled soil columns with layered compaction state.

    Parameters
    ----------
    resolution_m : float
        Column size [m].
    tile_cells : int
        Columns along a tile side [-].
    layer_bottoms_m : sequence of float
        Depth of each layer's bottom below the undisturbed surface, increasing [m].
    initial_density_kg_m3 : float
        Bulk density of undisturbed soil [kg/m^3].
    initial_max_stress_pa : float
        Largest stress the undisturbed soil has carried [Pa].
    coarsen_depth_ratio : float, default 0.0
        Deep layers use cells 2^k columns wide, the largest within this times the
        layer depth; 0 keeps every layer at ``resolution_m`` [-].
    soil_codes : SoilCodes, optional
        A terrain-code map's soils (:mod:`terrain_soil.core.soil_codes`): each column
        keeps its code index in :attr:`code_index`, and its undisturbed max stress.

    """

    def __init__(
        self,
        resolution_m: float,
        tile_cells: int,
        layer_bottoms_m: list[float] | NDArray,
        initial_density_kg_m3: float,
        initial_max_stress_pa: float,
        coarsen_depth_ratio: float = 0.0,
        soil_codes: SoilCodes | None = None,
    ) -> None:
        self.soil_codes = soil_codes
        self.resolution_m = float(resolution_m)
        self.coarsen_depth_ratio = float(coarsen_depth_ratio)
        self.tile_cells = int(tile_cells)
        bottoms = np.asarray(layer_bottoms_m, dtype=float)
        tops = np.concatenate(([0.0], bottoms[:-1]))
        self.layer_thickness_m = bottoms - tops
        self.layer_depth_m = 0.5 * (bottoms + tops)
        self.layer_bottoms_m = bottoms
        self.n_layers = len(bottoms)
        self.layer_level = np.array(
            [self._level(z, coarsen_depth_ratio) for z in self.layer_depth_m], dtype=np.int64
        )
        # Cells of layer k are 2**level[k] columns wide; only the cell's first column
        # (its anchor) stores the element of a coarse layer.
        self.layer_cell_m = self.resolution_m * 2.0**self.layer_level
        self.initial_density_kg_m3 = float(initial_density_kg_m3)
        # The kernels' density per code index when one density serves all.
        self._one_density = np.array([self.initial_density_kg_m3])
        self.initial_max_stress_pa = float(initial_max_stress_pa)
        if self.tile_cells & (self.tile_cells - 1):
            raise ValueError(f'tile_cells must be a power of two, got {self.tile_cells}')
        self._tile_shift = self.tile_cells.bit_length() - 1
        #: Columns along a tile side as a power of two: cells_per_tile = 4**tile_shift [-].
        self.tile_shift = self._tile_shift
        self.cells_per_tile = self.tile_cells**2
        #: Where each element of a tile is stored (coarse layers: their own cells only).
        self.layout = TileLayout(self._tile_shift, self.layer_level)
        #: Elements of a tile over all layers [-].
        self.elements_per_tile = self.layout.elements_per_tile
        # Snapshots being collected: each copies a tile before the grid first writes it.
        self._snapshots: list[PendingSnapshot] = []
        # About 1 GiB of address space at the defaults, backed only as tiles are used.
        self._reserve_tiles = max(16, (1 << 30) // (self.elements_per_tile * 32))
        self._forget_tiles()
        self._allocate(self._reserve_tiles)

    def empty_like(self) -> SoilGrid:
        """
        Return a new grid of the same resolution, tiles, layers and soils, with no tile.

        It spills nothing (no residency), whatever this grid does: a scratch grid to read
        tiles exported from this one (:meth:`restore_tile`, :meth:`columns`).
        """
        return SoilGrid(
            self.resolution_m,
            self.tile_cells,
            self.layer_bottoms_m,
            self.initial_density_kg_m3,
            self.initial_max_stress_pa,
            self.coarsen_depth_ratio,
            self.soil_codes,
        )

    def _level(self, depth_m: float, ratio: float) -> int:
        """Coarsening level of a layer: cells of at most ``ratio`` x depth, tiles stay whole."""
        level = 0
        while (
            self.resolution_m * 2 ** (level + 1) <= ratio * depth_m
            and self.tile_cells % 2 ** (level + 1) == 0
        ):
            level += 1
        return level

    # --- storage ------------------------------------------------------------
    def _allocate(self, capacity: int) -> None:
        # One row of four values per element, so a step gathers and scatters each
        # element's whole state at once: density, plastic density, max stress, last update.
        # Zeroed memory is only reserved until touched, so a large capacity costs nothing
        # until tiles are used (each is initialized when allocated) and the pool rarely
        # has to grow, which would copy it in the middle of a step.
        # Without huge pages (see pool_memory): a first touch must not wait for one.
        self.state = lazy_zeros((capacity, self.elements_per_tile, 4))
        #: Code index of every column, (tiles, cells), with a map only.
        self.code_index = None
        if self.soil_codes is not None:
            self.code_index = lazy_zeros((capacity, self.cells_per_tile), self.soil_codes.dtype)
        self._table_key: tuple[bytes, ...] | None = None
        self._blocks: dict[tuple[int, int, int, int], NDArray] = {}
        # The cached blocks that hold each tile: a release drops only those.
        self._tile_blocks: dict[tuple[int, int], set[tuple[int, int, int, int]]] = {}
        # Element indices handed out before this call may now be stale.
        self.generation = getattr(self, 'generation', 0) + 1
        #: Bumped when element indices from the tile table may be stale: a new pool, or a
        #: release of a tile the table holds. A release elsewhere (far tiles spilled every
        #: few steps) keeps the stencils' elements, so the step does not rebuild them.
        self.table_generation = getattr(self, 'table_generation', 0) + 1

    def _grow(self) -> None:
        old = self.state
        n = old.shape[0]
        old_codes = self.code_index
        self._allocate(2 * n)
        self.state[:n] = old
        if old_codes is not None:
            self.code_index[:n] = old_codes

    @property
    def density(self) -> NDArray:
        """Bulk density of every element, (tiles, elements) view [kg/m^3]."""
        return self.state[..., DENSITY]

    @property
    def plastic_density(self) -> NDArray:
        """Fully unloaded (permanent) density, view [kg/m^3]."""
        return self.state[..., PLASTIC]

    @property
    def max_stress(self) -> NDArray:
        """Largest stress carried so far, view [Pa]."""
        return self.state[..., MAX_STRESS]

    @property
    def last_update_s(self) -> NDArray:
        """Model time of each element's last update, view [s]."""
        return self.state[..., LAST_UPDATE]

    def layer_values(self, field: NDArray, layer: int) -> NDArray:
        """
        Return the elements of one layer of a per-element array, a view.

        ``field`` is (tiles, elements), e.g. :attr:`density`; the result is (tiles,
        cells of the layer), the layer's cells in row-major order within a tile.
        """
        return field[:, self.layout.layer_slice(layer)]

    @property
    def n_tiles(self) -> int:
        """Return the number of allocated (resident) tiles."""
        return len(self._slots)

    @property
    def tile_bytes(self) -> int:
        """Bytes of one tile's state (and its code indices with a map) [B]."""
        per_tile = self.state.nbytes // self.state.shape[0]
        if self.code_index is not None:
            per_tile += self.code_index.nbytes // self.code_index.shape[0]
        return per_tile

    @property
    def bytes_per_column(self) -> float:
        """Bytes of soil state per grid column, over all layers [B]."""
        return self.tile_bytes / self.cells_per_tile

    @property
    def memory_bytes(self) -> int:
        """Bytes of the soil state in use: the allocated tiles (the reserve is not touched)."""
        return self.n_tiles * self.tile_bytes

    def tile_slot(self, tile_x: int, tile_y: int) -> int:
        """Slot of a tile in the pool, allocating it if new (see ``on_missing_tile``)."""
        key = (tile_x, tile_y)
        slot = self._slots.get(key)
        if slot is None:
            if self.on_missing_tile is not None:
                arrays = self.on_missing_tile(key)
                if arrays is not None:
                    return self.restore_tile(key, arrays)
            slot = self._take_slot(key)
            tile = self.state[slot]
            tile[:, DENSITY] = self.initial_density_kg_m3
            tile[:, PLASTIC] = self.initial_density_kg_m3
            tile[:, MAX_STRESS] = self.initial_max_stress_pa
            tile[:, LAST_UPDATE] = 0.0
            if self.soil_codes is not None:
                # Each element has its anchor column's code.
                codes = self._set_codes(slot, key)[self.layout.element_column]
                soils = self.soil_codes
                tile[:, MAX_STRESS] = soils.initial_max_stress_pa[codes]
                if soils.density_varies:
                    tile[:, DENSITY] = soils.initial_density_kg_m3[codes]
                    tile[:, PLASTIC] = tile[:, DENSITY]
        return slot

    def _set_codes(self, slot: int, key: tuple[int, int]) -> NDArray:
        codes = self.soil_codes.tile_codes(*key, self.tile_cells, self.resolution_m)
        self.code_index[slot] = codes
        return codes

    def element_codes(self, index: NDArray) -> NDArray:
        """Code index (intp) of elements: a coarse element's is its anchor column's."""
        return element_codes(
            self.code_index, index, self.elements_per_tile, self.layout.element_column
        )

    def cell_of(self, x_m: NDArray, y_m: NDArray) -> tuple[NDArray, NDArray]:
        """Integer column indices (int64) of world positions."""
        return (
            np.floor(np.asarray(x_m) / self.resolution_m).astype(np.int64),
            np.floor(np.asarray(y_m) / self.resolution_m).astype(np.int64),
        )

    def stencil_elements(
        self,
        cell_x: NDArray,
        cell_y: NDArray,
        level: NDArray,
        dx: NDArray,
        dy: NDArray,
        layer: NDArray,
        half_extent_cells: NDArray,
    ) -> tuple[NDArray, NDArray, NDArray]:
        """
        Find the distinct elements of a batch of stencils, allocating their tiles.

        Row r is a stencil around column (``cell_x[r]``, ``cell_y[r]``): entry j is
        the element of layer ``layer[r, j]`` in the cell ``(dx, dy)[r, j]`` cells of
        that layer away (cells 2**``level`` columns wide), and every entry lies
        within ``half_extent_cells[r]`` columns of the centre. The tile table of the
        last call is kept, and the slots of each block of tiles, since wheels stay
        on the same tiles for many steps.

        Returns
        -------
        tuple of numpy.ndarray
            (element index of each distinct element, the first entry (flat over
            rows) that names it, and for every entry its position among the
            distinct elements).

        """
        t = self.tile_cells
        tile_x0 = (cell_x - half_extent_cells) // t
        tile_y0 = (cell_y - half_extent_cells) // t
        tile_x1 = (cell_x + half_extent_cells) // t
        tile_y1 = (cell_y + half_extent_cells) // t
        key = (tile_x0.tobytes(), tile_y0.tobytes(), tile_x1.tobytes(), tile_y1.tobytes())
        if key != self._table_key:
            rows = len(tile_x0)
            span = int(max((tile_x1 - tile_x0).max(), (tile_y1 - tile_y0).max())) + 1
            table = np.zeros((rows, span, span), dtype=np.int64)
            for r, block in enumerate(
                zip(tile_x0.tolist(), tile_y0.tolist(), tile_x1.tolist(), tile_y1.tolist())
            ):
                slots = self._blocks.get(block)
                if slots is None:
                    x0, y0, x1, y1 = block
                    slots = np.array(
                        [
                            [self.tile_slot(x, y) for y in range(y0, y1 + 1)]
                            for x in range(x0, x1 + 1)
                        ],
                        dtype=np.int64,
                    )
                    self._blocks[block] = slots
                    for x in range(x0, x1 + 1):
                        for y in range(y0, y1 + 1):
                            self._tile_blocks.setdefault((x, y), set()).add(block)
                table[r, : slots.shape[0], : slots.shape[1]] = slots
            self._table_key = key
            self._table = (table.reshape(-1), span)
        table, span = self._table
        n_entries = dx.size
        unique_elem = np.empty(n_entries, dtype=np.int64)
        first = np.empty(n_entries, dtype=np.int64)
        inverse = np.empty(n_entries, dtype=np.int64)
        count = stencil_elements(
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
            self._tile_shift,
            self.layout.layer_offset,
            self.elements_per_tile,
            unique_elem,
            first,
            inverse,
        )
        return unique_elem[:count], first[:count], inverse

    def _relaxation(self, time_constant_s: float | NDArray) -> tuple[NDArray, NDArray]:
        """Return the kernels' (time constants, codes): per code index, or one for all."""
        tau = np.atleast_1d(np.asarray(time_constant_s, dtype=np.float64))
        if tau.size == 1 or self.code_index is None:
            return np.ascontiguousarray(tau[:1]), NO_CODES
        return tau, self.code_index

    def gather(
        self, index: NDArray, now_s: float, time_constant_s: float | NDArray
    ) -> tuple[NDArray, NDArray, NDArray]:
        """
        Read the state of elements brought up to ``now_s``.

        Applies the zero-stress rebound since their last update (see :meth:`relax_all`)
        and returns copies of their density, plastic density and max stress.
        ``time_constant_s`` is one for all or one per code index [s].
        """
        n = len(index)
        density, plastic, max_stress = np.empty(n), np.empty(n), np.empty(n)
        gather_relaxed(
            self.state.reshape(-1, 4), index, float(now_s), *self._relaxation(time_constant_s),
            self.elements_per_tile, self.layout.element_column, density, plastic, max_stress,
        )
        return density, plastic, max_stress

    def scatter(
        self, index: NDArray, density: NDArray, plastic: NDArray, max_stress: NDArray, now_s: float
    ) -> None:
        """Write back the state of elements updated at ``now_s``."""
        if self._snapshots:
            self._before_write(np.unique(index // self.elements_per_tile))
        scatter_rows(self.state.reshape(-1, 4), index, density, plastic, max_stress, now_s)

    # --- lazy relaxation ------------------------------------------------------
    def relax_all(self, now_s: float, time_constant_s: float | NDArray) -> None:
        """Bring every allocated element up to ``now_s`` (before reading or saving)."""
        self._before_write()
        if self.n_tiles == 0:
            return
        relax_rows(
            self.state, self.resident_slots(), float(now_s), *self._relaxation(time_constant_s),
            self.layout.element_column,
        )

    # --- derived quantities ---------------------------------------------------
    def compression_m(
        self, thickness_m: NDArray, density: NDArray, initial_density: float | NDArray = None
    ) -> NDArray:
        """
        Compute the thickness lost by layers of undisturbed ``thickness_m`` [m].

        The layers are at ``density``, with their mass kept; ``initial_density`` is
        their undisturbed density (default the parameters' soil) [kg/m^3].
        """
        if initial_density is None:
            initial_density = self.initial_density_kg_m3
        return thickness_m * (1.0 - initial_density / density)

    def density_codes(self) -> tuple[NDArray, NDArray]:
        """Return the kernels' undisturbed density per code index and codes (no rows: one)."""
        if self.soil_codes is None or not self.soil_codes.density_varies:
            return self._one_density, NO_CODES
        return self.soil_codes.initial_density_kg_m3, self.code_index

    def element_initial_density(self, u_code: NDArray | None) -> float | NDArray:
        """Undisturbed density of elements of code indices ``u_code`` (None: no map) [kg/m^3]."""
        if u_code is None or not self.soil_codes.density_varies:
            return self.initial_density_kg_m3
        return self.soil_codes.initial_density_kg_m3[u_code]

    def tiles_near(self, centre_xy_m: tuple[float, float], radius_m: float) -> NDArray:
        """Slots of the allocated tiles that reach within ``radius_m`` of ``centre_xy_m``."""
        keys = self.tile_keys_array()
        size = self.tile_cells * self.resolution_m
        # Distance from the centre to the nearest point of each tile.
        gap_x = np.maximum(np.abs((keys[:, 0] + 0.5) * size - centre_xy_m[0]) - size / 2, 0.0)
        gap_y = np.maximum(np.abs((keys[:, 1] + 0.5) * size - centre_xy_m[1]) - size / 2, 0.0)
        return self.resident_slots()[gap_x * gap_x + gap_y * gap_y <= radius_m * radius_m]

    def columns(
        self,
        *,
        centre_xy_m: tuple[float, float] | None = None,
        radius_m: float | None = None,
        tiles: NDArray | None = None,
        now_s: float | None = None,
        time_constant_s: float | NDArray | None = None,
    ) -> dict[str, NDArray]:
        """
        Return the allocated columns: centre position, rut depth and layer densities.

        Parameters
        ----------
        centre_xy_m, radius_m : optional
            Only the tiles that reach within ``radius_m`` of ``centre_xy_m`` (a soil
            map near the vehicle need not visit the whole drive) [m].
        tiles : numpy.ndarray, optional
            Only these tile slots (from :meth:`tiles_near`); overrides the above.
        now_s, time_constant_s : float, optional
            Read the densities relaxed to ``now_s`` (the lazy rebound of elements
            the wheels left, see the module docstring) without changing the state;
            as stored when omitted [s]. The time constant may be one per code index.

        Returns
        -------
        dict
            ``x_m``, ``y_m`` (float64, column centres), ``rut_depth_m`` (>= 0 where
            the soil was compressed), ``density_kg_m3`` (columns x layers).

        """
        t = self.tile_cells
        if tiles is not None:
            slots = np.asarray(tiles, dtype=np.int64)
        elif centre_xy_m is not None and radius_m is not None:
            slots = self.tiles_near(centre_xy_m, radius_m)
        else:
            slots = self.resident_slots()
        keys = np.array([self._slot_keys[s] for s in slots.tolist()], np.int64).reshape(-1, 2)
        n = len(slots)
        if n == 0:
            empty = np.zeros(0)
            return {
                'x_m': empty,
                'y_m': empty,
                'rut_depth_m': empty,
                'density_kg_m3': np.zeros((0, self.n_layers)),
            }
        local = np.arange(self.cells_per_tile)
        cx = (keys[:, 0:1] * t + local[None, :] % t).ravel()
        cy = (keys[:, 1:2] * t + local[None, :] // t).ravel()
        # Layer by layer, each column reads its layer's element (a coarse layer's at the
        # cell's anchor column); (layers, columns) so that every pass is contiguous.
        dens = np.empty((self.n_layers, n * self.cells_per_tile))
        relax = now_s is not None and time_constant_s is not None
        column_densities(
            self.state,
            slots,
            self.layer_level,
            self.layout.layer_offset,
            self._tile_shift,
            float(now_s) if relax else 0.0,
            *self._relaxation(time_constant_s if relax else 1.0),
            relax,
            dens,
        )
        rut = np.zeros(n * self.cells_per_tile)
        for k in range(self.n_layers):
            rut += self.compression_m(
                self.layer_thickness_m[k], dens[k], self._column_initial_density(slots, k)
            )
        return {
            'x_m': (cx + 0.5) * self.resolution_m,
            'y_m': (cy + 0.5) * self.resolution_m,
            'rut_depth_m': rut,
            'density_kg_m3': dens.T,
        }

    def _column_initial_density(self, slots: NDArray, layer: int) -> float | NDArray:
        """Undisturbed density of layer ``layer`` at the columns of ``slots`` (its anchors')."""
        if self.soil_codes is None or not self.soil_codes.density_varies:
            return self.initial_density_kg_m3
        t, level = self.tile_cells, int(self.layer_level[layer])
        local = np.arange(self.cells_per_tile)
        anchor = ((local // t) >> level << level) * t + ((local % t) >> level << level)
        codes = self.code_index[slots][:, anchor]
        return self.soil_codes.initial_density_kg_m3[codes].ravel()

    # --- persistence (the file format is terrain_soil.core.soil_state's) -----------
    @property
    def signature(self) -> NDArray:
        """Return what a saved state must match: resolution, tile size, density, layers."""
        return np.concatenate(
            (
                [self.resolution_m, self.tile_cells, self.initial_density_kg_m3],
                self.layer_bottoms_m,
                self.layer_level,
            )
        )

    def tile_keys_array(self) -> NDArray:
        """Return the (tile_x, tile_y) of every allocated tile, by slot: (tiles, 2) int64."""
        return np.asarray(self.allocated_keys(), dtype=np.int64).reshape(-1, 2)

    def begin_snapshot(self, now_s: float) -> PendingSnapshot:
        """
        Start a copy-on-write snapshot of this moment, model time ``now_s`` (microseconds).

        Until :meth:`PendingSnapshot.collect` ends, the grid copies each tile into the
        snapshot before it first writes it (see :mod:`terrain_soil.core.snapshot`).
        """
        snapshot = PendingSnapshot(self, now_s)
        if not snapshot.done:
            self._snapshots.append(snapshot)
        return snapshot

    def forget_snapshot(self, snapshot: PendingSnapshot) -> None:
        """Stop copying tiles into ``snapshot`` (called when it is collected)."""
        if snapshot in self._snapshots:
            self._snapshots.remove(snapshot)

    def _before_write(self, slots: NDArray | None = None) -> None:
        """Let pending snapshots copy the tiles ``slots`` (all when None) before they change."""
        for snapshot in list(self._snapshots):
            snapshot.capture(slots)

    def snapshot(self, now_s: float, time_constant_s: float | NDArray) -> SoilState:
        """Copy the allocated tiles, relaxed to ``now_s``, into a soil-only state."""
        pending = self.begin_snapshot(now_s)
        slots = pending.slots
        density, plastic, max_stress, last_update = pending.collect_elements()
        # The relaxation of the elements' reads (same bits as columns() and gather()).
        tau, codes = self._relaxation(time_constant_s)
        if codes.shape[0]:
            codes = np.ascontiguousarray(codes[slots])
        relax_flat(
            density.reshape(-1), plastic.reshape(-1), last_update.reshape(-1), float(now_s),
            tau, codes, self.elements_per_tile, self.layout.element_column,
        )
        state = pending.state_of(density, plastic, max_stress, last_update)
        return dataclasses.replace(state, last_update_s=None)

    def save(self, path: str | Path, now_s: float, time_constant_s: float | NDArray) -> None:
        """Write the grid alone (no model part) to ``path``, relaxed to ``now_s``."""
        write_soil_state(self.snapshot(now_s, time_constant_s), path)

    def shift_last_update(self, gap_s: float) -> None:
        """Move every element's last update back by ``gap_s``: the soil rests that long [s]."""
        self._before_write()
        self.state[self.resident_slots(), :, LAST_UPDATE] -= gap_s
        if self.residency is not None:
            # The spilled tiles rest as long, applied when they come back.
            self.residency.shift_last_update(gap_s)

    def restore(self, state: SoilState, now_s: float) -> None:
        """
        Replace the soil state by a saved one, its elements current at ``now_s``.

        Raises
        ------
        SoilStateError
            For a state of another grid; the grid is unchanged then.

        """
        check_grid_signature(state, self.signature)
        self._before_write()
        keys = [(int(kx), int(ky)) for kx, ky in state.tile_keys.tolist()]
        n = len(keys)
        self._allocate(max(self._reserve_tiles, 1 << max(n - 1, 0).bit_length()))
        self._forget_tiles()
        for key in keys:
            self._take_slot(key)
        # A saved state holds every (layer, column); a coarse cell's element is its anchor's.
        columns = self.layout.from_columns
        self.density[:n] = columns(state.density_kg_m3)
        self.plastic_density[:n] = columns(state.plastic_density_kg_m3)
        self.max_stress[:n] = columns(state.max_stress_pa)
        self.last_update_s[:n] = (
            now_s if state.last_update_s is None else columns(state.last_update_s)
        )
        if self.soil_codes is not None:
            # The codes are not saved: they come from the map again.
            for slot, key in enumerate(keys):
                self._set_codes(slot, key)

    def reset(self) -> None:
        """Forget every tile: undisturbed soil everywhere (the spilled ones too)."""
        self._before_write()
        self._forget_tiles()
        self._allocate(self._reserve_tiles)
        if self.residency is not None:
            self.residency.clear()
