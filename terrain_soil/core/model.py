"""
TerrainModel: one step of the deformable-soil model for all wheels.

Each step, every wheel's contact patch (from tire radius, width, deflection and
the rut it sits in, :func:`terrain_soil.physics.contact_patch`) loads the soil
grid. Boussinesq stresses of the normal load (Eq. 1, integrated exactly over
the rectangular patch) and Cerruti stresses of the horizontal loads (Eq. 2,
likewise) add up at every soil element within reach (the stencils of
:mod:`terrain_soil.core.stencil`); the densities evolve by the compaction law
(Eq. 3, rebound, time constant); the sinkage is the compression of the layers
under the patch. From the sinkage and the wheel's motion come the
Janosi-Hanamoto thrust (Eq. 4), longitudinal and lateral bulldozing (Eqs. 5-6)
and the turning demand; power is an energy balance per mechanism and energy is
its time integral.

The model is pure NumPy: the node, the bag evaluator and the demo all call
:meth:`TerrainModel.step` with :class:`~terrain_soil.core.vehicle.WheelStates`
and read a :class:`~terrain_soil.core.results.StepResult`; they add no physics
of their own.
"""

from __future__ import annotations

from collections.abc import Mapping
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from terrain_soil.core.grid import SoilGrid
from terrain_soil.core.loading import Loading, Patches
from terrain_soil.core.model_state import SavedStateMixin
from terrain_soil.core.params import ParamError, SCHEMA, TerrainParams
from terrain_soil.core.results import MECHANISMS, StepResult
from terrain_soil.core.soil_codes import compaction_law, ShearSoil, SoilCodes, split_code_changes
from terrain_soil.core.soil_step import compact, Compacted, SoilLoad, StepResponse
from terrain_soil.core.spill import attach_residency, keep_resident, world_velocity
from terrain_soil.core.stencil import (
    block_lowering,
    covered_sinkage,
    patch_bins,
    patch_frame,
    StencilCache,
)
from terrain_soil.core.terrain_codes_out import wheel_terrain_codes
from terrain_soil.core.terrain_map import load_terrain_map, TerrainMapError
from terrain_soil.core.track_forces import TrackForces
from terrain_soil.core.vehicle import ModelError, wheel_arrays, WheelStates
from terrain_soil.core.warm_up import warm_kernels
from terrain_soil.core.wheel_forces import WheelForces
from terrain_soil.core.wheel_loads import (
    check_footprint_loads, vehicle_wheel_loads_n, wheel_load_array,
)

__all__ = ['ModelError', 'TerrainModel', 'compaction_law']

_STRUCTURAL = frozenset(s.name for s in SCHEMA if s.structural)


class TerrainModel(SavedStateMixin):
    """
    The deformable-soil terrain model for one vehicle's wheels.

    Parameters
    ----------
    params : TerrainParams or Mapping, optional
        Validated parameters, or a flat schema mapping; defaults to the schema
        defaults (the Stryker on CL soil).
    grid : SoilGrid, optional
        A soil grid of these parameters' grid and soil to share with other models
        (:class:`~terrain_soil.core.fleet.FleetModel`); default a new one.

    Raises
    ------
    ParamError
        For invalid parameters, and a ``soil.map_file`` that does not load (one
        line naming the file, code or key: :mod:`terrain_soil.core.terrain_map`).

    """

    def __init__(
        self,
        params: TerrainParams | Mapping[str, Any] | None = None,
        *,
        grid: SoilGrid | None = None,
    ) -> None:
        if not isinstance(params, TerrainParams):
            params = TerrainParams.from_mapping(params)
        self._params = params
        path = params['soil.map_file']
        # The map is read once; its soils are rebuilt from the soil.* of each update.
        try:
            self._map = load_terrain_map(Path(path).expanduser()) if path else None
        except TerrainMapError as err:
            raise ParamError(str(err)) from err
        self._configure(params, {})
        self._grid = self._new_grid() if grid is None else grid
        if grid is None:
            # A grid of its own spills far tiles to disk (grid.resident_radius_m); a shared
            # one is its owner's (FleetModel).
            attach_residency(self._grid, params)
        #: The one-line note of a spill store that could not be written, or None.
        self.spill_note: str | None = None
        self._stencils = self._new_stencils()
        self.reset()
        # The first model of a process loads the compiled kernels now, not in its first step.
        warm_kernels(params, TerrainModel)

    # --- construction ---------------------------------------------------------
    @property
    def params(self) -> TerrainParams:
        """Return the current parameters."""
        return self._params

    @property
    def grid(self) -> SoilGrid:
        """Return the soil state."""
        return self._grid

    @property
    def stencils(self) -> StencilCache:
        """Return the stencils of the patches and their element indices (for inspection)."""
        return self._stencils

    @property
    def rolling_radius_m(self) -> float:
        """Tire radius less its deflection: the wheel centre height over the flat patch [m]."""
        return self._rolling_radius_m

    @property
    def time_s(self) -> float:
        """Model time: the sum of the step lengths since the last reset [s]."""
        return self._time_s

    @property
    def relaxation_time_s(self) -> float | NDArray:
        """Deformation time constant of the grid's relaxation: one, or per code index [s]."""
        return self._tau

    @property
    def wheel_names(self) -> list[str]:
        """Wheel names in output order."""
        return self._params.wheel_names

    def _configure(self, p: TerrainParams, overrides: dict) -> None:
        try:
            codes = None if self._map is None else SoilCodes(self._map, p, overrides)
        except TerrainMapError as err:
            raise ParamError(str(err)) from err
        self._codes, self._code_overrides = codes, overrides
        v = p.values
        self._n = len(p.wheel_names)
        # Static loads from the CG (terrain_soil.physics.loads); a step may bring its own.
        self._load_n = vehicle_wheel_loads_n(p)
        self._load_n.flags.writeable = False
        check_footprint_loads(p, self._load_n)
        self._shear = ShearSoil.from_params(p)
        self._loading = Loading(p)
        # A tracked vehicle's tracks load the soil under their road wheels (track_forces).
        self._tracks = TrackForces(p, self._loading) if p.is_tracked else None
        self._forces = self._tracks or WheelForces(p, self._loading)
        self._width_m = self._forces.width_m
        self._rolling_radius_m = self._forces.rolling_radius_m
        self._depth_from_surface = bool(v['model.depth_from_surface'])
        self._vehicle_max_speed = v['vehicle.max_speed_m_s']
        self._law = compaction_law(p)
        self._tau = self._law.time_constant_s if codes is None else codes.relaxation_time_s

    def _new_grid(self) -> SoilGrid:
        p = self._params
        return SoilGrid(
            p['grid.resolution_m'],
            p['grid.tile_cells'],
            p['grid.layer_bottoms_m'],
            p.bulk_density_kg_m3,
            p.preconsolidation_stress_pa,
            p['grid.coarsen_depth_ratio'],
            self._codes,
        )

    def _new_stencils(self) -> StencilCache:
        return StencilCache(
            self._grid,
            width_m=self._width_m,
            reach_depth_ratio=self._params['grid.reach_depth_ratio'],
        )

    def update_parameters(self, changes: Mapping[str, Any]) -> None:
        """
        Change non-structural parameters; the soil state (ruts) is kept.

        ``terrain.codes.<name>.saturation_pct`` changes one code's law from then on
        (:func:`~terrain_soil.core.soil_codes.split_code_changes`); columns keep their code.

        Raises
        ------
        ParamError
            For an invalid value, or for a structural (read-only) parameter.

        """
        changes, code_changes = split_code_changes(changes, self._map)
        merged = {c: {**self._code_overrides.get(c, {}), **v} for c, v in code_changes.items()}
        overrides = {**self._code_overrides, **merged}
        structural = sorted(set(changes) & _STRUCTURAL)
        changed = [k for k in structural if changes[k] != self._params.values[k]]
        if changed:
            raise ParamError(
                f'{", ".join(changed)} cannot change at run time (they define the soil grid '
                'or the wheel set); restart with a new parameters file'
            )
        new = self._params.replace(changes)
        self._configure(new, overrides)
        self._params = new
        self._grid.soil_codes = self._codes  # new tiles' max stress; same map, same codes
        # Stencils depend on the tire width.
        if self._width_m != self._stencils.width_m:
            self._stencils = self._new_stencils()

    def reset(self) -> None:
        """Undisturbed soil, zero energies, model time 0."""
        self._grid.reset()
        self._time_s = 0.0
        n = self._n
        self._sinkage = np.zeros(n)
        self._force_x = np.zeros(n)
        self._force_y = np.zeros(n)
        self._energy = np.zeros((n, len(MECHANISMS)))
        self._patches = None

    def rest(self, dt_s: float) -> StepResult:
        """
        Let the model time pass by ``dt_s`` with no load (a fleet vehicle without inputs).

        The vehicle loads nothing and keeps its sinkage and energies; its clock keeps
        up with the fleet's, which shares the soil. Returns its zero-force result.
        """
        self._time_s += float(dt_s)
        return self.zero_result()

    def idle(self, gap_s: float) -> None:
        """
        Let the soil rest for ``gap_s`` without a step (a gap in the inputs).

        Every allocated element's last-update time moves back by ``gap_s``, so that the
        lazy relaxation toward the plastic density (see :mod:`terrain_soil.core.grid`)
        of its next touch or read accounts for the gap. Model time, energies, sinkage
        and forces are unchanged.

        Parameters
        ----------
        gap_s : float
            Time the soil rests, >= 0 [s].

        """
        self._grid.shift_last_update(gap_s)

    # --- geometry -----------------------------------------------------------------
    def contact_patch(self, sinkage_m: NDArray) -> tuple[NDArray, NDArray]:
        """
        Contact length and forward offset of the patch centre at a sinkage.

        See :func:`terrain_soil.physics.contact_patch` (``uniform``) and
        :mod:`terrain_soil.core.loading` (``keller2005``), with this model's tire.

        Returns
        -------
        tuple of numpy.ndarray
            (contact length [m], forward offset of the patch centre [m]).

        """
        length, offset, _ = self._loading.contact(sinkage_m)
        return length, offset

    @property
    def patches(self) -> Patches | None:
        """Return the contact patches of the last step (None before the first)."""
        return self._patches

    @property
    def loading(self) -> Loading:
        """Return the contact model and stress measure in use."""
        return self._loading

    def sigma_z_at(self, x_m: ArrayLike, y_m: ArrayLike, depth_m: ArrayLike) -> NDArray:
        """
        Vertical stress the last step's contact patches put at world points [Pa].

        The same stresses the grid's elements received in that step (summed over
        the wheels, Eqs. 1 and 2 with this model's contact model and concentration
        factor), at any point: ``depth_m`` is the depth below the loaded surface,
        which for an element is its original depth less the compression above it
        (``model.depth_from_surface``). Zero before the first step.

        Parameters
        ----------
        x_m, y_m, depth_m : array_like
            World position and depth (> 0) of the points, broadcast together [m].

        Returns
        -------
        numpy.ndarray
            sigma_z, compression positive, shaped like the broadcast inputs [Pa].

        """
        return self._loading.sigma_z_at(self._patches, x_m, y_m, depth_m)

    # --- the step ------------------------------------------------------------------
    def step(self, dt_s: float, wheels: WheelStates) -> StepResult:
        """
        Advance the soil by ``dt_s`` under the given wheel states.

        The three phases of :mod:`terrain_soil.core.soil_step` for this one vehicle:
        :meth:`load_soil`, :func:`~terrain_soil.core.soil_step.compact`, :meth:`respond`,
        then the soil written and :meth:`commit`.

        Parameters
        ----------
        dt_s : float
            Step length, > 0 [s].
        wheels : WheelStates
            One entry per wheel, in :attr:`wheel_names` order.

        Returns
        -------
        StepResult

        Raises
        ------
        ModelError
            On a non-positive or non-finite step, wheel states of the wrong
            shape or not finite, or a step whose outputs or soil state are not
            finite (e.g. a spin rate of 1e300 rad/s). The state is unchanged then:
            the soil is written and the energies kept only once all is finite.

        """
        load = self.load_soil(dt_s, wheels)
        (compacted,), update = compact(self._grid, [load])
        response = self.respond(load, compacted)
        update.apply(self._grid)
        result = self.commit(response)
        self.keep_resident([wheels])
        return result

    def keep_resident(self, wheels: list[WheelStates]) -> None:
        """Spill far tiles and allocate those ahead for these wheels (after a step)."""
        if self._grid.residency is None:
            return
        x = np.concatenate([w.x_m for w in wheels])
        y = np.concatenate([w.y_m for w in wheels])
        vx, vy = world_velocity(
            np.concatenate([w.heading_rad for w in wheels]),
            np.concatenate([w.vx_m_s for w in wheels]),
            np.concatenate([w.vy_m_s for w in wheels]),
        )
        self.spill_note = keep_resident(self._grid, x, y, vx, vy) or self.spill_note

    def close(self) -> None:
        """Close the grid's spill store: its files are removed (the resident soil stays)."""
        if self._grid.residency is not None:
            self._grid.residency.close()
            self._grid.residency = None

    def load_soil(self, dt_s: float, wheels: WheelStates) -> SoilLoad:
        """
        Load the grid with this vehicle's patches for a step (phase 1; the soil is unchanged).

        The patches (from the last step's sinkage and forces), the soil elements in
        reach of them (their tiles allocated), the elements' state at the model time
        and the compaction stress of every (patch, element) pair (Eqs. 1-2).

        Raises
        ------
        ModelError
            On a non-positive or non-finite step, or wheel states of the wrong shape or
            not finite.

        """
        dt = float(dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ModelError(f'step length must be a positive number of seconds, got {dt_s!r}')
        x, y, heading, vx, vy, spin, yaw_rate = wheel_arrays(wheels, self._n)
        equal_only = self._loading.footprint is not None
        load = wheel_load_array(wheels, self._load_n, equal_only=equal_only)
        grid = self._grid
        res = grid.resolution_m
        t0 = self._time_s

        tracks = self._tracks
        if tracks is None:
            patches = self._loading.patches(
                x, y, heading, self._sinkage, load, self._force_x, self._force_y
            )
        else:
            patches = tracks.patches(x, y, heading, load, self._force_x, self._force_y)
            heading = tracks.per_patch(heading)
        # Patches: one per wheel, or one per road wheel of a track.
        length, width = patches.length_m, patches.width_m
        c, s = patches.cos_heading, patches.sin_heading
        pcx, pcy = patches.centre_x_m, patches.centre_y_m

        # Elements in reach of every wheel, one stencil per (heading, length) bin, as
        # (wheels, elements) arrays so that per-wheel values broadcast as columns.
        stencils = self._stencils
        st = stencils.stencil_set(*patch_bins(heading, length))
        depth = st.depth_m
        valid = st.valid
        ccx, ccy = grid.cell_of(pcx, pcy)
        topo = stencils.topology(ccx, ccy)
        u_elem, inverse = topo.u_elem, topo.inverse

        # Element positions in each patch frame: small numbers, so float32 is exact enough.
        f32 = np.float32
        xi, eta = patch_frame(
            ccx, ccy, pcx, pcy, c, s, st.level, st.offset_x_m, st.offset_y_m, res
        )
        # With a map of several soils, each element has its code's soil (index u_code).
        codes = self._codes
        u_code = None if codes is None or codes.uniform else grid.element_codes(u_elem)
        rho0 = grid.element_initial_density(u_code)
        old = grid.gather(u_elem, t0, self._tau)
        if self._depth_from_surface:
            # Depth below the current surface: the layers above have been compressed.
            # (surface_lowering, its column blocks kept with the topology)
            lowering = block_lowering(
                grid.state.reshape(-1, 4),
                u_elem,
                stencils.lowering_blocks(),
                grid.layer_level,
                grid.layer_thickness_m,
                *grid.density_codes(),
                grid.tile_shift,
                grid.layout.layer_offset,
                grid.layout.element_column,
            )
            # (A guard only: the lowering is less than the original depth while the layers
            # keep any thickness; the floor keeps float32 rounding off zero.)
            depth = np.maximum(
                depth - lowering.astype(f32)[inverse].reshape(depth.shape), f32(0.05) * depth
            )
        if u_code is None:
            sigma = self._loading.compaction_stress(patches, xi, eta, depth)
        else:
            stress_args = (patches, xi, eta, depth)
            sigma = codes.compaction_stress(self._loading, u_code, inverse, stress_args)
        sigma = (sigma * valid).ravel().astype(np.float64)
        surface = (st.near_patch, st.layer, valid, xi, eta, length, width), (ccx, ccy, res)
        return SoilLoad(
            dt_s=dt, t0_s=t0, t1_s=t0 + dt, motion=(vx, vy, spin, yaw_rate), load_n=load,
            patches=patches, stencils=st, topology=topo, cells=(ccx, ccy), xi=xi, eta=eta,
            depth=depth, u_code=u_code, rho0=rho0, old=old, sigma=sigma, surface=surface,
            codes=codes, shear=self._shear, law=self._law,
        )

    def respond(self, load: SoilLoad, compacted: Compacted) -> StepResponse:
        """
        Sinkage, forces and power of this vehicle on the compacted soil (phase 3).

        Nothing is committed: :meth:`commit` does that once every vehicle's response
        and the soil state are finite.

        Raises
        ------
        ModelError
            For a non-finite output or soil state.

        """
        grid = self._grid
        res = grid.resolution_m
        st, topo, inverse = load.stencils, load.topology, load.topology.inverse
        xi, eta, n_patches = load.xi, load.eta, load.n_patches
        length, width = load.patches.length_m, load.patches.width_m
        rho_new, plastic_new, max_new = compacted.density, compacted.plastic, compacted.max_stress
        p_compaction, soil = compacted.power_compaction_w, compacted.soil
        f32 = np.float32
        # Sinkage: the compression of the soil under each patch, layer by layer the mean of
        # the cells weighted by the share of each cell inside the patch (a box filter), so
        # that it does not jump as cells enter and leave a patch at an oblique heading.
        u_compression = grid.compression_m(topo.u_thickness_m, rho_new, load.rho0)
        sinkage = covered_sinkage(
            st.near_patch,
            xi.reshape(-1),
            eta.reshape(-1),
            st.inv_cell_m.reshape(-1),
            0.5 * length,
            0.5 * width,
            st.owner_layer.reshape(-1),
            inverse,
            u_compression,
            n_patches,
            grid.n_layers,
        )

        # The surface just ahead of each patch (one cell long), below which the wedge forms.
        if self._depth_from_surface:
            ahead = covered_sinkage(
                st.near_patch,
                (xi - (0.5 * length + 0.5 * res).astype(f32)[:, None]).reshape(-1),
                eta.reshape(-1),
                st.inv_cell_m.reshape(-1),
                np.full(n_patches, 0.5 * res),
                0.5 * width,
                st.owner_layer.reshape(-1),
                inverse,
                grid.compression_m(topo.u_thickness_m, load.old[0], load.rho0),
                n_patches,
                grid.n_layers,
            )
        else:
            ahead = np.zeros(n_patches)
        tracks = self._tracks
        deepest = None
        if tracks is not None:
            sinkage, ahead, p_compaction, soil, deepest = tracks.collect(
                sinkage, ahead, p_compaction, soil
            )

        # Nothing is committed before every output and the soil state are finite, so that
        # a failed step leaves the state as it was.
        result, energy = self._forces(
            load.dt_s, load.t1_s, sinkage, ahead, *load.motion, p_compaction, soil,
            load.load_n, self._energy,
        )
        finite = (
            np.isfinite(result.wheel_table()).all()
            and np.isfinite(result.vehicle_row()).all()
            and np.isfinite(energy).all()
            and np.isfinite(rho_new).all()
            and np.isfinite(plastic_new).all()
            and np.isfinite(max_new).all()
        )
        if not finite:
            raise ModelError('the step gave a non-finite output; the soil state is kept')
        codes_out = wheel_terrain_codes(
            grid, topo.u_elem, inverse, *load.surface, n_patches, load.u_code, compacted.counts
        )
        if tracks is not None:
            codes_out = tracks.terrain_codes(codes_out)
            result.extras['sinkage_max_m'] = deepest
        result.terrain_code = codes_out
        stress_pairs = (
            xi, eta, load.depth, load.patches.pressure_pa, length,
            load.sigma.reshape(n_patches, -1), st.valid,
        )
        return StepResponse(
            result, energy, sinkage, load.patches, load.t1_s, stress_pairs, load.n_elements
        )

    def commit(self, response: StepResponse) -> StepResult:
        """Keep a finite response as this vehicle's state (after the soil is written)."""
        result = response.result
        self._energy = response.energy_j
        self._force_x, self._force_y = result.force_x_n, result.force_y_n
        result.extras.update(n_elements=response.n_elements, stress_pairs=response.stress_pairs)
        self._patches = response.patches
        self._time_s = response.time_s
        self._sinkage = response.sinkage_m
        return result

    def zero_result(self) -> StepResult:
        """
        Build a result with zero forces and power (for stale inputs).

        Sinkage and energy stay at their current values.
        """
        n = self._n
        zeros = np.zeros(n)
        length = self._forces.contact_length_m(self._sinkage)
        energy = self._energy.sum(axis=1)
        return StepResult(
            time_s=self._time_s,
            wheel_names=self.wheel_names,
            sinkage_m=self._sinkage.copy(),
            force_x_n=zeros,
            force_y_n=zeros.copy(),
            force_z_n=zeros.copy(),
            torque_n_m=zeros.copy(),
            power_w=zeros.copy(),
            power_compaction_w=zeros.copy(),
            power_longitudinal_bulldozing_w=zeros.copy(),
            power_lateral_bulldozing_w=zeros.copy(),
            power_shear_w=zeros.copy(),
            energy_j=energy,
            slip=zeros.copy(),
            lateral_displacement_m=zeros.copy(),
            contact_length_m=length,
            energy_by_mechanism_j=self._energy.copy(),
            total_power_w=0.0,
            total_energy_j=float(energy.sum()),
            max_turning_speed_m_s=self._vehicle_max_speed,
            slide_out_margin=1.0,
            turn_radius_m=1e9,
            terrain_code=np.zeros(n, dtype=np.int64),
        )
