"""
Stencils: the soil elements within reach of each contact patch, and their indices.

A stencil lists, relative to the cell of the patch centre, every element (a
cell of one layer) whose centre lies within ``grid.reach_depth_ratio`` x its
depth of a patch, with the constants of its layer. Patch headings are binned
by :data:`HEADING_BIN_RAD` and lengths by :data:`LENGTH_QUANTUM_M`, so a stencil
is built once per (heading, length) bin and a wheel keeps it for many steps.

:class:`StencilCache` keeps the stencils of every bin met so far, the
:class:`StencilSet` of the current wheels (one row per wheel, replaced in place
when a wheel changes bin) and its :class:`Topology` (the grid's element index
of every entry, kept while no wheel changes cell or bin).

The compiled kernels place the elements in each patch frame and add up over
the (wheel, entry) pairs. No physics here: the stresses, the compaction law and
the power come from :mod:`terrain_soil.physics`; these loops only place and add
up, which NumPy would do in a dozen passes over arrays too small to amortize them.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.grid import SoilGrid
from terrain_soil.core.lowering import block_lowering, lowering_blocks, surface_lowering

__all__ = [
    'ENTRY',
    'HEADING_BIN_RAD',
    'LENGTH_QUANTUM_M',
    'Stencil',
    'StencilCache',
    'StencilSet',
    'Topology',
    'block_lowering',
    'covered_sinkage',
    'lowering_blocks',
    'patch_bins',
    'patch_frame',
    'share_power',
    'surface_lowering',
]

#: Width of a heading bin; a patch and its rotation by pi share a stencil [rad].
HEADING_BIN_RAD = math.radians(5.0)
#: Contact lengths are rounded up to a multiple of this [m].
LENGTH_QUANTUM_M = 0.02
_N_HEADING_BINS = int(round(math.pi / HEADING_BIN_RAD))
# Stencils are padded to a multiple of this many entries.
_PAD_QUANTUM = 16

#: The fields of one stencil entry, and their types: its cell offset and layer, and the
#: constants of that layer.
ENTRY = np.dtype(
    [
        ('dx', np.int64),
        ('dy', np.int64),
        ('layer', np.int64),
        ('level', np.int64),
        ('depth_m', np.float32),
        ('offset_x_m', np.float32),
        ('offset_y_m', np.float32),
        ('valid', np.float32),
        ('inv_cell_m', np.float32),
        ('near', np.bool_),
        ('thickness_m', np.float64),
        ('volume_factor', np.float64),
    ]
)


def patch_bins(heading_rad: NDArray, length_m: NDArray) -> tuple[NDArray, NDArray]:
    """
    Bin each patch by its heading and contact length.

    Parameters
    ----------
    heading_rad : numpy.ndarray
        Patch heading in the world frame [rad].
    length_m : numpy.ndarray
        Contact length [m].

    Returns
    -------
    tuple of numpy.ndarray
        (heading bin in [0, 36), length bin = ceil(length / quantum)), int64.

    """
    hbin = (np.mod(heading_rad, math.pi) // HEADING_BIN_RAD).astype(np.int64) % _N_HEADING_BINS
    lbin = np.ceil(length_m / LENGTH_QUANTUM_M).astype(np.int64)
    return hbin, lbin


@dataclass(frozen=True)
class Stencil:
    """
    Elements (relative to the patch-centre cell) within reach of one patch shape.

    Attributes
    ----------
    fields : dict of numpy.ndarray
        One array per :data:`ENTRY` field, an entry per element, padded to a
        multiple of 16 entries.
    pad : dict
        The values that fill a row up to a longer capacity: the first element
        with ``valid`` = 0 and ``near`` False, so that it adds nothing.
    half_extent_cells : int
        Every entry's column lies within this many columns of the centre [-].

    """

    fields: dict[str, NDArray]
    pad: dict[str, Any]
    half_extent_cells: int

    def __len__(self) -> int:
        return len(self.fields['dx'])


class StencilSet:
    """
    The stencils of all wheels as (wheels, capacity) arrays.

    A wheel whose bin changes has its row replaced in place (:meth:`set_rows`);
    only a stencil longer than the capacity needs a new set.

    Parameters
    ----------
    stencils : list of Stencil
        One per wheel, each at most ``capacity`` long.
    n_layers : int
        Layers of the grid [-].
    capacity : int
        Entries per row [-].

    Attributes
    ----------
    dx, dy, layer, level, depth_m, offset_x_m, offset_y_m, valid, inv_cell_m, near,
    thickness_m, volume_factor : numpy.ndarray
        One (wheels, capacity) array per :data:`ENTRY` field.
    half_extent_cells : numpy.ndarray
        Per wheel, the reach of its stencil in columns [-].
    owner_layer : numpy.ndarray
        Per entry, ``wheel * n_layers + layer``: the (wheel, layer) sum it adds to.
    near_patch : numpy.ndarray
        Flat indices of the entries that can overlap their patch.

    """

    def __init__(self, stencils: list[Stencil], n_layers: int, capacity: int) -> None:
        n = len(stencils)
        self.capacity = capacity
        self._n_layers = n_layers
        self._rows = np.arange(n)[:, None]
        for name in ENTRY.names:
            setattr(self, name, np.empty((n, capacity), dtype=ENTRY[name]))
        self.half_extent_cells = np.zeros(n, dtype=np.int64)
        self.set_rows(list(range(n)), stencils)

    def set_rows(self, rows: list[int], stencils: list[Stencil]) -> None:
        """Put ``stencils`` (each at most ``capacity`` long) into ``rows``."""
        for w, st in zip(rows, stencils):
            k = len(st)
            for name, values in st.fields.items():
                row = getattr(self, name)[w]
                row[:k] = values
                row[k:] = st.pad[name]
            self.half_extent_cells[w] = st.half_extent_cells
        self.owner_layer = self._rows * self._n_layers + self.layer
        self.near_patch = np.flatnonzero(self.near)


@dataclass(frozen=True)
class Topology:
    """
    The distinct soil elements of every (wheel, stencil entry) pair.

    Attributes
    ----------
    unique : numpy.ndarray
        Per distinct element, the first flat entry that names it.
    u_elem : numpy.ndarray
        Per distinct element, its index in the grid state.
    inverse : numpy.ndarray
        Per flat entry, its position among the distinct elements.
    u_volume_factor : numpy.ndarray
        Per distinct element, undisturbed mass (thickness x cell area x density) [kg].
    u_thickness_m : numpy.ndarray
        Per distinct element, undisturbed layer thickness [m].

    """

    unique: NDArray
    u_elem: NDArray
    inverse: NDArray
    u_volume_factor: NDArray
    u_thickness_m: NDArray


class StencilCache:
    """
    The stencils of one tire width on one grid, the current wheels' set and its topology.

    Parameters
    ----------
    grid : SoilGrid
        Gives the layers and maps cells to elements.
    width_m : float
        Patch (tire) width [m].
    reach_depth_ratio : float
        Elements are in reach within this many layer depths of the patch [-].

    """

    def __init__(self, grid: SoilGrid, *, width_m: float, reach_depth_ratio: float) -> None:
        self._grid = grid
        self.width_m = width_m
        self._reach = reach_depth_ratio
        self._stencils: dict[tuple[int, int], Stencil] = {}
        self._set: StencilSet | None = None
        self._keys: list[tuple[int, int]] | None = None
        self._version = 0
        self._topology_key: tuple[Any, ...] | None = None
        self._topology: Topology | None = None
        self._blocks: tuple[Topology, tuple] | None = None

    @property
    def current(self) -> StencilSet | None:
        """Return the set the last :meth:`stencil_set` call returned (None before the first)."""
        return self._set

    @property
    def current_bins(self) -> list[tuple[int, int]] | None:
        """Return the (heading, length) bin of each row of :attr:`current`."""
        return None if self._keys is None else list(self._keys)

    @property
    def version(self) -> int:
        """How many times the current set was built or had rows replaced [-]."""
        return self._version

    def stencil(self, heading_bin: int, length_bin: int) -> Stencil:
        """Return the elements within reach of a patch of this (heading, length) bin (kept)."""
        key = (heading_bin, length_bin)
        st = self._stencils.get(key)
        if st is not None:
            return st
        grid = self._grid
        half_l = 0.5 * length_bin * LENGTH_QUANTUM_M
        half_b = 0.5 * self.width_m
        angle = (heading_bin + 0.5) * HEADING_BIN_RAD
        sdx, sdy, lay, near, half_extent = _stencil_cells(
            half_l,
            half_b,
            math.cos(angle),
            math.sin(angle),
            math.sin(0.5 * HEADING_BIN_RAD),
            self._reach,
            grid.layer_depth_m,
            grid.layer_cell_m,
            grid.layer_level,
        )
        cell = grid.layer_cell_m[lay]
        values = {
            'dx': sdx,
            'dy': sdy,
            'layer': lay,
            'level': grid.layer_level[lay],
            'depth_m': grid.layer_depth_m[lay],
            'offset_x_m': sdx * cell,
            'offset_y_m': sdy * cell,
            'valid': 1.0,
            'inv_cell_m': 1.0 / cell,
            'near': near,
            'thickness_m': grid.layer_thickness_m[lay],
            'volume_factor': grid.layer_thickness_m[lay]
            * cell
            * cell
            * grid.initial_density_kg_m3,
        }
        # Padded to a multiple of the quantum: stencils of neighbouring bins then have one
        # length, and the set's capacity rarely has to change. Padding repeats the first
        # element with valid = 0 and near False, so that it adds nothing.
        n, capacity = len(lay), -(-len(lay) // _PAD_QUANTUM) * _PAD_QUANTUM
        fields, pad = {}, {}
        for name, v in values.items():
            a = np.empty(capacity, dtype=ENTRY[name])
            a[:n] = v
            pad[name] = {'valid': 0.0, 'near': False}.get(name, a[0])
            a[n:] = pad[name]
            fields[name] = a
        st = Stencil(fields=fields, pad=pad, half_extent_cells=half_extent)
        self._stencils[key] = st
        return st

    def stencil_set(self, heading_bins: NDArray, length_bins: NDArray) -> StencilSet:
        """Return the stacked stencils for these bins, replacing the rows that changed bin."""
        keys = list(zip(heading_bins.tolist(), length_bins.tolist()))
        old = self._keys
        if keys == old:
            return self._set
        stencils = [self.stencil(h, k) for h, k in keys]
        longest = max(len(st) for st in stencils)
        if old is None or longest > self._set.capacity:
            self._set = StencilSet(stencils, self._grid.n_layers, longest)
        else:
            changed = [w for w, (a, b) in enumerate(zip(keys, old)) if a != b]
            self._set.set_rows(changed, [stencils[w] for w in changed])
        self._keys = keys
        self._version += 1
        return self._set

    def topology(self, cell_x: NDArray, cell_y: NDArray) -> Topology:
        """
        Element indices of the current set at the patch-centre cells, and the shared ones.

        Kept while no wheel changes cell or bin and the grid keeps the tiles of its tile
        table (``grid.table_generation``): at a 1 kHz step a wheel at 3 m/s stays in a 5 cm
        cell for about 16 steps.
        """
        grid = self._grid
        st = self._set
        key = (self._version, cell_x.tobytes(), cell_y.tobytes(), grid.table_generation)
        if key == self._topology_key:
            return self._topology
        u_elem, unique, inverse = grid.stencil_elements(
            cell_x, cell_y, st.level, st.dx, st.dy, st.layer, st.half_extent_cells
        )
        topo = Topology(
            unique=unique,
            u_elem=u_elem,
            inverse=inverse,
            u_volume_factor=st.volume_factor.reshape(-1).take(unique),
            u_thickness_m=st.thickness_m.reshape(-1).take(unique),
        )
        self._topology_key = key
        self._topology = topo
        return topo

    def lowering_blocks(self) -> tuple:
        """Return the column blocks of the current topology's elements (kept with it)."""
        topo = self._topology
        if self._blocks is None or self._blocks[0] is not topo:
            grid = self._grid
            blocks = lowering_blocks(
                topo.u_elem, grid.layer_level, grid.tile_shift, grid.layout.element_layer,
                grid.layout.element_column,
            )
            self._blocks = (topo, blocks)
        return self._blocks[1]


# --- compiled bookkeeping ------------------------------------------------------------
@numba.njit(
    'Tuple((int64[:], int64[:], int64[:], boolean[:], int64))(float64, float64, float64, '
    'float64, float64, float64, float64[:], float64[:], int64[:])',
    cache=True,
    nogil=True,
)
def _stencil_cells(
    half_length,
    half_width,
    cos_heading,
    sin_heading,
    sin_half_bin,
    reach_ratio,
    layer_depth,
    layer_cell,
    layer_level,
):  # pragma: no cover - compiled
    """
    Find the cells of every layer within reach of a patch of one (heading, length) bin.

    Per layer, a cell (dx, dy) of that layer's size, relative to the patch-centre
    cell, is in reach when its centre lies within ``reach_ratio`` x depth of the
    patch rectangle, plus slack for the heading bin (a rotation by up to half a bin)
    and for the patch centre lying anywhere in its cell. ``near`` marks the cells
    that can overlap the patch. Cells run row by row (dy outer, dx inner), layer
    after layer.

    Returns
    -------
    tuple
        (dx, dy, layer, near, half extent in columns of the stencil's reach).

    """
    half_diag = math.hypot(half_length, half_width)
    total = 0
    for k in range(layer_depth.shape[0]):
        margin = (
            reach_ratio * layer_depth[k]
            + half_diag * sin_half_bin
            + layer_cell[k] * math.sqrt(0.5)
        )
        m = int(math.ceil((half_diag + margin) / layer_cell[k])) + 1
        total += (2 * m + 1) * (2 * m + 1)
    dx = np.empty(total, dtype=np.int64)
    dy = np.empty(total, dtype=np.int64)
    layer = np.empty(total, dtype=np.int64)
    near = np.empty(total, dtype=np.bool_)
    n = 0
    half_extent = 0
    for k in range(layer_depth.shape[0]):
        cell = layer_cell[k]
        margin = reach_ratio * layer_depth[k] + half_diag * sin_half_bin + cell * math.sqrt(0.5)
        # Cells that can overlap the patch wherever in its cell the patch centre lies.
        reach_cell = cell * 1.5 + half_diag * sin_half_bin
        m = int(math.ceil((half_diag + margin) / cell)) + 1
        widest = -1
        for gy in range(-m, m + 1):
            for gx in range(-m, m + 1):
                px = gx * cell
                py = gy * cell
                xi = cos_heading * px + sin_heading * py
                eta = -sin_heading * px + cos_heading * py
                dist = math.hypot(max(abs(xi) - half_length, 0.0), max(abs(eta) - half_width, 0.0))
                if dist <= margin:
                    dx[n] = gx
                    dy[n] = gy
                    layer[n] = k
                    near[n] = dist <= reach_cell
                    n += 1
                    widest = max(widest, abs(gx), abs(gy))
        if widest >= 0:
            # A coarse element's anchor lies up to one cell below the patch-centre cell.
            half_extent = max(half_extent, (widest + 1) << layer_level[k])
    return dx[:n], dy[:n], layer[:n], near[:n], half_extent


@numba.njit(
    'UniTuple(float32[:, :], 2)(int64[:], int64[:], float64[:], float64[:], float64[:], '
    'float64[:], int64[:, :], float32[:, :], float32[:, :], float64)',
    cache=True,
    nogil=True,
)
def patch_frame(
    cell_x,
    cell_y,
    centre_x,
    centre_y,
    cos_heading,
    sin_heading,
    level,
    offset_x,
    offset_y,
    resolution,
):  # pragma: no cover - compiled
    """
    Every stencil element's position in its patch frame: xi along the heading, eta to its left.

    The element's position is the centre of its cell, from the patch centre
    (``centre_x``, ``centre_y``) [m] in the cell (``cell_x``, ``cell_y``). That
    cell, a whole number of cells of each layer from the world origin, is taken
    in float64 relative to the patch centre; the small remainder and the stencil
    offsets (``offset_x``, ``offset_y``) [m] are float32.

    Returns
    -------
    tuple of numpy.ndarray
        (xi, eta), float32, shaped like ``level`` [m].

    """
    rows, width = level.shape
    xi = np.empty((rows, width), dtype=np.float32)
    eta = np.empty((rows, width), dtype=np.float32)
    for r in range(rows):
        cw = np.float32(cos_heading[r])
        sw = np.float32(sin_heading[r])
        for j in range(width):
            lv = level[r, j]
            cell = resolution * (1 << lv)
            ex = np.float32(((cell_x[r] >> lv) + 0.5) * cell - centre_x[r]) + offset_x[r, j]
            ey = np.float32(((cell_y[r] >> lv) + 0.5) * cell - centre_y[r]) + offset_y[r, j]
            xi[r, j] = cw * ex + sw * ey
            eta[r, j] = cw * ey - sw * ex
    return xi, eta


@numba.njit('float64[:](float64[:], int64[:], float64[:], int64)', cache=True, nogil=True)
def share_power(sigma, inverse, u_power, n_wheels):  # pragma: no cover - compiled
    """
    Per-wheel share of the elements' compaction power [W].

    Each element's power ``u_power`` is shared in proportion to each wheel's
    compressive stress ``sigma`` on it (one entry per (wheel, element) pair,
    ``inverse`` maps it to its element); an element no wheel compresses gives
    nothing.
    """
    total = np.zeros(u_power.shape[0])
    for p in range(sigma.shape[0]):
        if sigma[p] > 0.0:
            total[inverse[p]] += sigma[p]
    out = np.zeros(n_wheels)
    per_wheel = sigma.shape[0] // n_wheels
    for p in range(sigma.shape[0]):
        if sigma[p] > 0.0:
            u = inverse[p]
            out[p // per_wheel] += u_power[u] * (sigma[p] / total[u])
    return out


@numba.njit(
    'float64[:](int64[:], float32[:], float32[:], float32[:], float64[:], float64, '
    'int64[:], int64[:], float64[:], int64, int64)',
    cache=True,
    nogil=True,
)
def covered_sinkage(
    near,
    xi,
    eta,
    inv_cell,
    half_length,
    half_width,
    owner_layer,
    inverse,
    u_compression,
    n_wheels,
    n_layers,
):  # pragma: no cover - compiled
    """
    Sinkage of each wheel [m].

    Per layer, the mean compression ``u_compression`` [m] of the cells near the
    patch, weighted by the share of each cell inside the patch (a box filter of
    the patch half length and half width [m]), summed over the layers.
    """
    per_wheel = xi.shape[0] // n_wheels
    covered = np.zeros(n_wheels * n_layers)
    weighted = np.zeros(n_wheels * n_layers)
    for q in range(near.shape[0]):
        p = near[q]
        w = p // per_wheel
        along = min(max(0.5 + (half_length[w] - abs(xi[p])) * inv_cell[p], 0.0), 1.0)
        across = min(max(0.5 + (half_width - abs(eta[p])) * inv_cell[p], 0.0), 1.0)
        cover = along * across
        if cover > 0.0:
            b = owner_layer[p]
            covered[b] += cover
            weighted[b] += cover * u_compression[inverse[p]]
    sinkage = np.zeros(n_wheels)
    for b in range(n_wheels * n_layers):
        if covered[b] > 0.0:
            sinkage[b // n_layers] += weighted[b] / covered[b]
    return sinkage
