"""
The phases of a model step, so that several vehicles can share one compaction of the soil.

A step of :class:`~terrain_soil.core.model.TerrainModel` has three phases:

1. each vehicle loads the grid (:meth:`TerrainModel.load_soil` gives a :class:`SoilLoad`:
   its contact patches, the soil elements in reach of them and the compaction stress of
   every (patch, element) pair, Eqs. 1-2);
2. the soil compacts once (:func:`compact`): the stresses of all loads on an element add
   up and the element's density follows the compaction law (Eq. 3) at the summed
   stress; each patch is charged the compaction power of an element in proportion to
   its share of the stress there;
3. each vehicle's sinkage and forces follow from the new densities
   (:meth:`TerrainModel.respond`), and once every output is finite the soil is
   written (:meth:`SoilUpdate.apply`) and the vehicles' states committed.

With one load, :func:`compact` is the one-vehicle step exactly (the same arithmetic in
the same order); with several (:class:`~terrain_soil.core.fleet.FleetModel`) the
elements of all loads are merged into one distinct set first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from terrain_soil import physics
from terrain_soil.core.grid import SoilGrid
from terrain_soil.core.grid_kernels import merge_elements
from terrain_soil.core.loading import Patches
from terrain_soil.core.soil_codes import ShearSoil, SoilCodes
from terrain_soil.core.stencil import share_power, StencilSet, Topology

__all__ = ['compact', 'Compacted', 'SoilLoad', 'SoilUpdate', 'StepResponse']


@dataclass
class SoilLoad:
    """
    One vehicle's load on the grid in one step (phase 1), before the soil changes.

    Attributes
    ----------
    dt_s, t0_s, t1_s : float
        Step length, and model time at its start and end [s].
    motion : tuple of numpy.ndarray
        Per wheel (vx [m/s], vy [m/s], spin [rad/s], yaw rate [rad/s]).
    load_n : numpy.ndarray
        Normal load per wheel [N].
    patches : Patches
        The contact patches (one per wheel, or per road wheel of a track).
    stencils : StencilSet
        The stencil of each patch (rows: patches).
    topology : Topology
        The distinct elements of the (patch, entry) pairs.
    cells : tuple of numpy.ndarray
        Column indices (x, y) of the patch centres [-].
    xi, eta, depth : numpy.ndarray
        (patches, entries) element positions in the patch frames and depths, float32 [m].
    u_code : numpy.ndarray or None
        Code index per distinct element (None without a map of several soils).
    rho0 : float or numpy.ndarray
        Undisturbed density of the distinct elements [kg/m^3].
    old : tuple of numpy.ndarray
        (density [kg/m^3], plastic density [kg/m^3], max stress [Pa]) of the distinct
        elements at ``t0_s``.
    sigma : numpy.ndarray
        Flat (patch, entry) compaction stress, zero on padding, float64 [Pa].
    surface : tuple
        The stencils' surface entries and patch sizes, and the centre cells
        (:meth:`SoilCodes.step_soils`, :func:`wheel_terrain_codes`).
    codes : SoilCodes or None
        The map's soils (None without a map).
    shear : ShearSoil
        The parameters' shear soil.
    law : terrain_soil.physics.CompactionLaw
        The parameters' compaction law.

    """

    dt_s: float
    t0_s: float
    t1_s: float
    motion: tuple
    load_n: NDArray
    patches: Patches
    stencils: StencilSet
    topology: Topology
    cells: tuple
    xi: NDArray
    eta: NDArray
    depth: NDArray
    u_code: NDArray | None
    rho0: float | NDArray
    old: tuple
    sigma: NDArray
    surface: tuple
    codes: SoilCodes | None
    shear: ShearSoil
    law: Any

    @property
    def n_patches(self) -> int:
        """Return the number of contact patches [-]."""
        return len(self.patches.length_m)

    @property
    def n_elements(self) -> int:
        """Return the number of distinct elements this load reaches [-]."""
        return len(self.topology.u_elem)


@dataclass
class Compacted:
    """
    One load's view of the compacted soil (phase 2).

    Attributes
    ----------
    density, plastic, max_stress : numpy.ndarray
        New state of the load's distinct elements ([kg/m^3], [kg/m^3], [Pa]).
    power_compaction_w : numpy.ndarray
        Compaction power charged to each patch [W].
    soil : ShearSoil
        The shear soil of each patch (scalars when one soil serves all).
    counts : numpy.ndarray or None
        Surface cells of each code inside each patch (None: one soil).

    """

    density: NDArray
    plastic: NDArray
    max_stress: NDArray
    power_compaction_w: NDArray
    soil: ShearSoil
    counts: NDArray | None


@dataclass
class SoilUpdate:
    """
    The new state of every element a step compacted, written by :meth:`apply`.

    Attributes
    ----------
    elements : numpy.ndarray
        Element indices in the grid state [-].
    density, plastic, max_stress : numpy.ndarray
        Their new state ([kg/m^3], [kg/m^3], [Pa]).
    time_s : float
        Model time of the update [s].
    n_elements : int
        Number of distinct elements [-].

    """

    elements: NDArray
    density: NDArray
    plastic: NDArray
    max_stress: NDArray
    time_s: float
    n_elements: int = field(default=0)

    def apply(self, grid: SoilGrid) -> None:
        """Write the new state into ``grid`` (once every output of the step is finite)."""
        grid.scatter(self.elements, self.density, self.plastic, self.max_stress, self.time_s)


def compact(grid: SoilGrid, loads: Sequence[SoilLoad]) -> tuple[list[Compacted], SoilUpdate]:
    """
    Compact the soil once under the loads of one step, their stresses added (Eq. 3).

    Parameters
    ----------
    grid : SoilGrid
        The grid all loads are on (read only: the update is returned).
    loads : sequence of SoilLoad
        One per vehicle, all of the same step (``dt_s``, ``t1_s``).

    Returns
    -------
    tuple
        (one :class:`Compacted` per load, the :class:`SoilUpdate` of the step).

    """
    if len(loads) == 1:
        return _compact_one(grid, loads[0])
    if _apart(loads):
        # No element in reach of two vehicles: each compacts as it would alone.
        parts = [_compact_one(grid, ld) for ld in loads]
        updates = [u for _, u in parts]
        update = SoilUpdate(
            *(np.concatenate([getattr(u, f) for u in updates])
              for f in ('elements', 'density', 'plastic', 'max_stress')),
            loads[0].t1_s,
            sum(u.n_elements for u in updates),
        )
        return [c for part, _ in parts for c in part], update
    return _compact_union(grid, loads)


def _apart(loads: Sequence[SoilLoad]) -> bool:
    """Tell whether the loads' stencils reach disjoint boxes of cells (no shared element)."""
    boxes = []
    for ld in loads:
        cx, cy = ld.cells
        # A stencil reaches at most half_extent_cells columns (coarse cells: their anchors
        # stay within it) from its patch's centre cell.
        reach = int(ld.stencils.half_extent_cells.max()) + 1
        boxes.append((cx.min() - reach, cx.max() + reach, cy.min() - reach, cy.max() + reach))
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            if a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]:
                return False
    return True


def _compact_one(grid: SoilGrid, load: SoilLoad) -> tuple[list[Compacted], SoilUpdate]:
    """Compact under one vehicle: its distinct elements are the step's."""
    topo, sigma, dt = load.topology, load.sigma, load.dt_s
    inverse, u_code = topo.inverse, load.u_code
    rho_old, plastic_old, max_old = load.old
    # Stresses of several wheels on one element add up.
    n_elements = len(topo.unique)
    u_sigma = np.bincount(inverse, sigma, minlength=n_elements)

    # Each element compacts by its own soil's law; the patch's soil shears (scalars
    # without a map, or when every code has the parameters' soil).
    soil, elem_law, counts = load.shear, load.law, None
    if u_code is not None:
        elem_law, soil, counts = load.codes.step_soils(u_code, inverse, *load.surface)
    rho_new, plastic_new, max_new = physics.compaction_step(
        rho_old, plastic_old, max_old, u_sigma, dt, elem_law
    )
    # The stencil's element masses are of the parameters' soil.
    volume = topo.u_volume_factor * (load.rho0 / grid.initial_density_kg_m3) / rho_old
    u_power = physics.compaction_power_w(u_sigma, rho_old, rho_new, volume, dt)

    # Each patch is charged the power of an element in proportion to its stress there.
    p_compaction = share_power(sigma, inverse, u_power, load.n_patches)
    compacted = Compacted(rho_new, plastic_new, max_new, p_compaction, soil, counts)
    update = SoilUpdate(topo.u_elem, rho_new, plastic_new, max_new, load.t1_s, n_elements)
    return [compacted], update


def _compact_union(
    grid: SoilGrid, loads: Sequence[SoilLoad]
) -> tuple[list[Compacted], SoilUpdate]:
    """Compact under several vehicles: their elements merged, stresses added."""
    dt = loads[0].dt_s
    sizes = [ld.n_elements for ld in loads]
    all_elem = np.concatenate([ld.topology.u_elem for ld in loads])
    # One distinct set over all loads, sorted (np.unique's result: a hash merge, then a
    # sort of the distinct elements only); the first load naming an element gives its
    # state (every load gathered it at the same time, so all give the same).
    first = np.empty(len(all_elem), dtype=np.int64)
    to_global = np.empty(len(all_elem), dtype=np.int64)
    elements = np.empty(len(all_elem), dtype=np.int64)
    n_elements = merge_elements(all_elem, elements, first, to_global)
    order = np.argsort(elements[:n_elements])
    elements, first = elements[order], first[order]
    rank = np.empty(n_elements, dtype=np.int64)
    rank[order] = np.arange(n_elements)
    local_to_global = np.split(rank[to_global], np.cumsum(sizes)[:-1])
    pair_global = [g[ld.topology.inverse] for g, ld in zip(local_to_global, loads)]

    def merged(values: list) -> NDArray:
        return np.concatenate(
            [np.broadcast_to(v, (n,)) for v, n in zip(values, sizes)]
        ).take(first)

    rho_old = merged([ld.old[0] for ld in loads])
    plastic_old = merged([ld.old[1] for ld in loads])
    max_old = merged([ld.old[2] for ld in loads])
    volume_factor = merged([ld.topology.u_volume_factor for ld in loads])
    rho0 = loads[0].rho0 if np.isscalar(loads[0].rho0) else merged([ld.rho0 for ld in loads])

    u_sigma = np.zeros(n_elements)
    positive_sigma = np.zeros(n_elements)
    compressive = [np.maximum(ld.sigma, 0.0) for ld in loads]
    for pairs, ld, comp in zip(pair_global, loads, compressive):
        u_sigma += np.bincount(pairs, ld.sigma, minlength=n_elements)
        positive_sigma += np.bincount(pairs, comp, minlength=n_elements)

    # The law of each element (its code's), as one vehicle's step chooses it.
    law, codes = loads[0].law, loads[0].codes
    if loads[0].u_code is not None:
        code = merged([ld.u_code for ld in loads])
        uniform = code.size == 0 or (code == code[0]).all()
        law = codes.laws[int(code[0]) if code.size else 0] if uniform else codes.element_law(code)
    rho_new, plastic_new, max_new = physics.compaction_step(
        rho_old, plastic_old, max_old, u_sigma, dt, law
    )
    volume = volume_factor * (rho0 / grid.initial_density_kg_m3) / rho_old
    u_power = physics.compaction_power_w(u_sigma, rho_old, rho_new, volume, dt)

    # Power per pascal of compressive stress on each element (none where no patch presses).
    per_pa = np.divide(
        u_power, positive_sigma, out=np.zeros(n_elements), where=positive_sigma > 0.0
    )
    out = []
    for g, pairs, ld, comp in zip(local_to_global, pair_global, loads, compressive):
        soil, counts = ld.shear, None
        if ld.u_code is not None:
            _, soil, counts = ld.codes.step_soils(ld.u_code, ld.topology.inverse, *ld.surface)
        # A patch's share of an element's power is its share of the compressive stress
        # of all patches of all vehicles on that element.
        p_compaction = (comp * per_pa[pairs]).reshape(ld.n_patches, -1).sum(axis=1)
        out.append(
            Compacted(rho_new[g], plastic_new[g], max_new[g], p_compaction, soil, counts)
        )
    update = SoilUpdate(elements, rho_new, plastic_new, max_new, loads[0].t1_s, n_elements)
    return out, update


@dataclass
class StepResponse:
    """
    One vehicle's outputs of a step, computed but not yet committed (phase 3).

    Attributes
    ----------
    result : StepResult
        The step's result.
    energy_j : numpy.ndarray
        (wheels, mechanisms) energies after the step [J].
    sinkage_m : numpy.ndarray
        Sinkage per wheel after the step [m].
    patches : Patches
        The step's contact patches.
    time_s : float
        Model time at the end of the step [s].
    stress_pairs : tuple
        (xi, eta, depth, pressure, length, sigma, valid) of the (patch, entry) pairs.
    n_elements : int
        Distinct elements this vehicle reached [-].

    """

    result: Any
    energy_j: NDArray
    sinkage_m: NDArray
    patches: Patches
    time_s: float
    stress_pairs: tuple
    n_elements: int
