"""
TerrainModel: one step of the deformable-soil model for all wheels.

Each step, every wheel's contact patch (from tire radius, width, deflection and
the rut it sits in) loads the soil grid. Boussinesq stresses of the normal load
(Eq. 1, integrated exactly over the rectangular patch) and Cerruti stresses of
the horizontal loads (Eq. 2, likewise) add up at every soil element within
reach; the densities evolve by the compaction law (Eq. 3, rebound, time
constant); the sinkage is the compression of the layers under the patch. From
the sinkage and the wheel's motion come the Janosi-Hanamoto thrust (Eq. 4),
longitudinal and lateral bulldozing (Eqs. 5-6) and the turning demand; power
is an energy balance per mechanism and energy is its time integral.

The model is pure NumPy: the node, the bag evaluator and the demo all call
:meth:`TerrainModel.step` and add no physics of their own.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from terrain_soil import physics
from terrain_soil.params import ParamError, SCHEMA, TerrainParams
from terrain_soil.soil_grid import SoilGrid

__all__ = [
    "MECHANISMS",
    "VEHICLE_FIELDS",
    "WHEEL_FIELDS",
    "ModelError",
    "StepResult",
    "TerrainModel",
    "WheelStates",
    "compaction_law",
    "wheel_states_from_vehicle",
]

MECHANISMS = ("compaction", "longitudinal_bulldozing", "lateral_bulldozing", "shear")

#: Per-wheel output fields, in the order of :meth:`StepResult.wheel_table`.
WHEEL_FIELDS = (
    "sinkage_m",
    "force_x_n",
    "force_y_n",
    "force_z_n",
    "torque_n_m",
    "power_w",
    "power_compaction_w",
    "power_longitudinal_bulldozing_w",
    "power_lateral_bulldozing_w",
    "power_shear_w",
    "energy_j",
    "slip",
    "lateral_displacement_m",
    "contact_length_m",
)

#: Vehicle output fields, in the order of :meth:`StepResult.vehicle_row`.
VEHICLE_FIELDS = (
    "total_power_w",
    "total_energy_j",
    "max_turning_speed_m_s",
    "slide_out_margin",
    "turn_radius_m",
)

_HEADING_BIN_RAD = math.radians(5.0)
_LENGTH_QUANTUM_M = 0.02
_STRUCTURAL = frozenset(s.name for s in SCHEMA if s.structural)
# Lateral displacement reported once the tire slides out: K ln(1000).
_SLIDE_FRACTION = 0.999


class ModelError(ValueError):
    """Inputs the model cannot step with; the message says what is wrong."""


@dataclass(frozen=True)
class WheelStates:
    """
    State of every wheel for one step, one array entry per wheel (params order).

    Attributes
    ----------
    x_m, y_m : numpy.ndarray
        Wheel centre in the world frame, float64 [m].
    heading_rad : numpy.ndarray
        Direction of the wheel's rolling axis x in the world frame [rad].
    vx_m_s, vy_m_s : numpy.ndarray
        Velocity of the wheel centre in the wheel frame (x forward, y left) [m/s].
    spin_rad_s : numpy.ndarray
        Wheel spin rate, positive rolling forward [rad/s].
    yaw_rate_rad_s : numpy.ndarray
        Yaw rate of the vehicle the wheel belongs to [rad/s].
    """

    x_m: NDArray
    y_m: NDArray
    heading_rad: NDArray
    vx_m_s: NDArray
    vy_m_s: NDArray
    spin_rad_s: NDArray
    yaw_rate_rad_s: NDArray

    def as_arrays(self, n: int) -> tuple[NDArray, ...]:
        """The fields as float64 arrays of length n; raises ModelError otherwise."""
        names = ("x_m", "y_m", "heading_rad", "vx_m_s", "vy_m_s", "spin_rad_s", "yaw_rate_rad_s")
        table = np.empty((len(names), n))
        try:
            for row, k in zip(table, names):
                row[...] = getattr(self, k)
        except (ValueError, TypeError) as err:
            shapes = {k: np.shape(getattr(self, k)) for k in names}
            raise ModelError(f"wheel states must have one entry per wheel ({n}), got {shapes}") from err
        if not np.isfinite(table).all():
            bad = [k for k, row in zip(names, table) if not np.isfinite(row).all()]
            raise ModelError(f"wheel states not finite: {', '.join(bad)}")
        return tuple(table)


def compaction_law(params: TerrainParams) -> physics.CompactionLaw:
    """
    The compaction law of the soil in ``params`` (SI units).

    The virgin compression curve passes through (preconsolidation stress, bulk
    density + rebound) at the reference saturation: the undisturbed soil has
    carried the preconsolidation stress and rebounded from it.
    """
    v = params.values
    rebound = v["soil.rebound_g_cm3"] * 1e3
    return physics.CompactionLaw(
        reference_density_kg_m3=params.bulk_density_kg_m3 + rebound,
        reference_stress_pa=v["soil.preconsolidation_stress_kpa"] * 1e3,
        compression_index_kg_m3=v["soil.compression_index_g_cm3"] * 1e3,
        saturation=v["soil.saturation_pct"] / 100.0,
        reference_saturation=v["soil.reference_saturation_pct"] / 100.0,
        saturation_slope_kg_m3=v["soil.saturation_slope_g_cm3"] * 1e3,
        rebound_kg_m3=rebound,
        time_constant_s=v["soil.time_constant_s"],
    )


def wheel_states_from_vehicle(
    params: TerrainParams,
    *,
    x_m: float,
    y_m: float,
    yaw_rad: float,
    vx_m_s: float,
    vy_m_s: float,
    yaw_rate_rad_s: float,
    spin_rad_s: NDArray,
    steer_rad: NDArray | None = None,
) -> WheelStates:
    """
    Wheel states of a rigid vehicle from its base pose, body twist and joint values.

    Parameters
    ----------
    params : TerrainParams
        Gives the wheel positions in the base frame.
    x_m, y_m, yaw_rad : float
        Base pose in the world frame [m], [rad].
    vx_m_s, vy_m_s, yaw_rate_rad_s : float
        Base twist in the base frame [m/s], [rad/s].
    spin_rad_s : numpy.ndarray
        Spin rate of each wheel [rad/s].
    steer_rad : numpy.ndarray, optional
        Steer angle of each wheel (0 where it does not steer) [rad].

    Returns
    -------
    WheelStates
    """
    wx = np.asarray(params["vehicle.wheel_x_m"], dtype=float)
    wy = np.asarray(params["vehicle.wheel_y_m"], dtype=float)
    steer = np.zeros_like(wx) if steer_rad is None else np.asarray(steer_rad, dtype=float)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    # Velocity of each wheel centre in the base frame: v + omega x r.
    vbx = vx_m_s - yaw_rate_rad_s * wy
    vby = vy_m_s + yaw_rate_rad_s * wx
    cs, ss = np.cos(steer), np.sin(steer)
    return WheelStates(
        x_m=x_m + c * wx - s * wy,
        y_m=y_m + s * wx + c * wy,
        heading_rad=yaw_rad + steer,
        vx_m_s=cs * vbx + ss * vby,
        vy_m_s=-ss * vbx + cs * vby,
        spin_rad_s=np.asarray(spin_rad_s, dtype=float),
        yaw_rate_rad_s=np.full_like(wx, yaw_rate_rad_s),
    )


@dataclass
class StepResult:
    """
    Outputs of one step: per-wheel arrays (params wheel order) and vehicle totals.

    Every per-wheel attribute is named as in :data:`WHEEL_FIELDS`;
    ``energy_by_mechanism_j`` has one column per :data:`MECHANISMS` entry.
    """

    time_s: float
    wheel_names: list[str]
    sinkage_m: NDArray
    force_x_n: NDArray
    force_y_n: NDArray
    force_z_n: NDArray
    torque_n_m: NDArray
    power_w: NDArray
    power_compaction_w: NDArray
    power_longitudinal_bulldozing_w: NDArray
    power_lateral_bulldozing_w: NDArray
    power_shear_w: NDArray
    energy_j: NDArray
    slip: NDArray
    lateral_displacement_m: NDArray
    contact_length_m: NDArray
    energy_by_mechanism_j: NDArray
    total_power_w: float
    total_energy_j: float
    max_turning_speed_m_s: float
    slide_out_margin: float
    turn_radius_m: float
    extras: dict[str, Any] = field(default_factory=dict, repr=False)

    def wheel_table(self) -> NDArray:
        """Per-wheel outputs as an (n_wheels, len(WHEEL_FIELDS)) float64 array (read-only)."""
        # Built once: the node, the evaluator and the finiteness check all read it.
        table = self.extras.get("_wheel_table")
        if table is None:
            table = np.stack([getattr(self, f) for f in WHEEL_FIELDS], axis=1).astype(np.float64)
            table.flags.writeable = False
            self.extras["_wheel_table"] = table
        return table

    def vehicle_row(self) -> NDArray:
        """Vehicle outputs as a float64 array in :data:`VEHICLE_FIELDS` order."""
        return np.array([getattr(self, f) for f in VEHICLE_FIELDS], dtype=np.float64)


@dataclass
class _Stencil:
    """
    Elements (relative to the patch-centre cell) within reach of one patch shape.

    Arrays are padded to ``capacity`` entries; padding repeats the first element
    with ``valid`` = 0 so that it adds nothing.
    """

    dx: NDArray
    dy: NDArray
    layer: NDArray
    depth_m: NDArray
    offset_x_m: NDArray
    offset_y_m: NDArray
    valid: NDArray
    near: NDArray
    half_extent_cells: int

    def padded(self, capacity: int) -> _Stencil:
        """This stencil padded to ``capacity`` entries."""
        extra = capacity - len(self.dx)
        if extra <= 0:
            return self

        def pad(a: NDArray, value: Any = None) -> NDArray:
            return np.concatenate((a, np.full(extra, a[0] if value is None else value, a.dtype)))

        return _Stencil(pad(self.dx), pad(self.dy), pad(self.layer), pad(self.depth_m),
                        pad(self.offset_x_m), pad(self.offset_y_m), pad(self.valid, 0.0),
                        pad(self.near, False), self.half_extent_cells)


_PAD_QUANTUM = 64


@dataclass(frozen=True)
class _StencilSet:
    """The stencils of all wheels stacked into (wheels, elements) arrays, with per-element
    constants of their layers."""

    dx: NDArray
    dy: NDArray
    layer: NDArray
    level: NDArray
    level_index: NDArray
    owner_layer: NDArray
    depth_m: NDArray
    offset_x_m: NDArray
    offset_y_m: NDArray
    inv_cell_m: NDArray
    valid: NDArray
    half_extent_cells: NDArray
    thickness_m: NDArray
    volume_factor: NDArray
    near_patch: NDArray
    n_levels: int

    @classmethod
    def stack(cls, stencils: list[_Stencil], grid: SoilGrid) -> _StencilSet:
        capacity = max(len(st.dx) for st in stencils)
        sts = [st.padded(capacity) for st in stencils]
        n = len(sts)
        layer = np.stack([st.layer for st in sts])
        level = grid.layer_level[layer]
        n_levels = int(grid.layer_level.max()) + 1
        cell = grid.layer_cell_m[layer]
        return cls(
            dx=np.stack([st.dx for st in sts]),
            dy=np.stack([st.dy for st in sts]),
            layer=layer,
            level=level,
            level_index=np.arange(n)[:, None] * n_levels + level,
            owner_layer=np.arange(n)[:, None] * grid.n_layers + layer,
            depth_m=np.stack([st.depth_m for st in sts]),
            offset_x_m=np.stack([st.offset_x_m for st in sts]),
            offset_y_m=np.stack([st.offset_y_m for st in sts]),
            inv_cell_m=(1.0 / cell).astype(np.float32),
            valid=np.stack([st.valid for st in sts]),
            half_extent_cells=np.array([st.half_extent_cells for st in sts]),
            thickness_m=grid.layer_thickness_m[layer],
            volume_factor=grid.layer_thickness_m[layer] * cell * cell * grid.initial_density_kg_m3,
            near_patch=np.flatnonzero(np.stack([st.near for st in sts])),
            n_levels=n_levels,
        )


@dataclass(frozen=True)
class _Topology:
    """Flat element index of every (wheel, stencil entry) pair and its de-duplication."""

    elem: NDArray
    rep: NDArray
    unique: NDArray
    u_elem: NDArray
    inverse: NDArray
    u_volume_factor: NDArray


class TerrainModel:
    """
    The deformable-soil terrain model for one vehicle's wheels.

    Parameters
    ----------
    params : TerrainParams or Mapping, optional
        Validated parameters, or a flat schema mapping; defaults to the schema
        defaults (the Stryker on CL soil).
    """

    def __init__(self, params: TerrainParams | Mapping[str, Any] | None = None) -> None:
        if not isinstance(params, TerrainParams):
            params = TerrainParams.from_mapping(params)
        self._params = params
        self._configure(params)
        self._grid = self._new_grid()
        self._stencils: dict[tuple[int, int], _Stencil] = {}
        self._stack_key: tuple[bytes, bytes] | None = None
        self._topology_key: tuple[Any, ...] | None = None
        self.reset()

    # --- construction ---------------------------------------------------------
    @classmethod
    def from_yaml(cls, path: str | Path) -> TerrainModel:
        """Build from a ROS parameters file (vehicle + soil)."""
        return cls(TerrainParams.from_yaml(path))

    @property
    def params(self) -> TerrainParams:
        """Current parameters."""
        return self._params

    @property
    def grid(self) -> SoilGrid:
        """The soil state."""
        return self._grid

    @property
    def rolling_radius_m(self) -> float:
        """Tire radius less its deflection: the wheel centre height over the flat patch [m]."""
        return self._rolling_radius_m

    @property
    def time_s(self) -> float:
        """Model time: the sum of the step lengths since the last reset [s]."""
        return self._time_s

    @property
    def wheel_names(self) -> list[str]:
        """Wheel names in output order."""
        return self._params.wheel_names

    def _configure(self, p: TerrainParams) -> None:
        v = p.values
        self._n = len(p.wheel_names)
        self._wheel_load_n = p.wheel_load_n
        self._radius_m = p.tire_radius_m
        self._width_m = v["vehicle.tire_width_m"]
        deflection = v["vehicle.tire_deflection_m"]
        self._rolling_radius_m = self._radius_m - deflection
        # The deflected tire's flat contact, a chord at depth delta.
        self._flat_length_m = 2.0 * math.sqrt(deflection * (2.0 * self._radius_m - deflection))
        self._cohesion_pa = p.cohesion_pa
        self._phi_rad = p.friction_angle_rad
        self._k_m = v["soil.shear_modulus_m"]
        self._gamma = p.unit_weight_n_per_m3
        self._min_speed = v["model.min_speed_m_s"]
        self._cerruti = bool(v["model.cerruti"])
        self._concentration = v["soil.concentration_factor"]
        self._vehicle_max_speed = v["vehicle.max_speed_m_s"]
        self._law = compaction_law(p)

    def _new_grid(self) -> SoilGrid:
        v = self._params.values
        return SoilGrid(
            v["grid.resolution_m"],
            v["grid.tile_cells"],
            v["grid.layer_bottoms_m"],
            self._params.bulk_density_kg_m3,
            v["soil.preconsolidation_stress_kpa"] * 1e3,
            v["grid.coarsen_depth_ratio"],
        )

    def update_parameters(self, changes: Mapping[str, Any]) -> None:
        """
        Change non-structural parameters; the soil state (ruts) is kept.

        Raises
        ------
        ParamError
            For an invalid value, or for a structural (read-only) parameter.
        """
        structural = sorted(set(changes) & _STRUCTURAL)
        changed = [k for k in structural if changes[k] != self._params[k]]
        if changed:
            raise ParamError(
                f"{', '.join(changed)} cannot change at run time (they define the soil grid "
                "or the wheel set); restart with a new parameters file"
            )
        new = self._params.replace(changes)
        self._params = new
        self._configure(new)
        # Stencils depend on the tire width.
        self._stencils.clear()
        self._stack_key = None

    def reset(self) -> None:
        """Undisturbed soil, zero energies, model time 0."""
        self._grid.reset()
        self._time_s = 0.0
        n = self._n
        self._sinkage = np.zeros(n)
        self._force_x = np.zeros(n)
        self._force_y = np.zeros(n)
        self._energy = np.zeros((n, len(MECHANISMS)))

    def save_state(self, path: str | Path) -> None:
        """Write the soil state atomically (see :meth:`SoilGrid.save`)."""
        self._grid.save(path, self._time_s, self._law.time_constant_s)

    def load_state(self, path: str | Path) -> None:
        """Restore a saved soil state; ruts come back exactly. Energies are kept."""
        self._grid.load(path, self._time_s)

    # --- geometry -----------------------------------------------------------------
    def _stencil(self, heading_bin: int, length_bin: int) -> _Stencil:
        key = (heading_bin, length_bin)
        st = self._stencils.get(key)
        if st is not None:
            return st
        grid = self._grid
        half_l = 0.5 * length_bin * _LENGTH_QUANTUM_M
        half_b = 0.5 * self._width_m
        reach = self._params["grid.reach_depth_ratio"]
        angle = (heading_bin + 0.5) * _HEADING_BIN_RAD
        c, s = math.cos(angle), math.sin(angle)
        half_diag = math.hypot(half_l, half_b)
        dx, dy, layer, near = [], [], [], []
        half_extent = 0
        for k, (depth, cell, level) in enumerate(
                zip(grid.layer_depth_m, grid.layer_cell_m, grid.layer_level)):
            # Slack covers the heading bin (rotation by half a bin) and the patch centre
            # lying anywhere in its cell of this layer.
            margin = reach * depth + half_diag * math.sin(0.5 * _HEADING_BIN_RAD) + cell * math.sqrt(0.5)
            m = int(math.ceil((half_diag + margin) / cell)) + 1
            off = np.arange(-m, m + 1)
            gx, gy = (a.ravel() for a in np.meshgrid(off, off, indexing="xy"))
            px, py = gx * cell, gy * cell
            xi = c * px + s * py
            eta = -s * px + c * py
            dist = np.hypot(np.maximum(np.abs(xi) - half_l, 0.0),
                            np.maximum(np.abs(eta) - half_b, 0.0))
            keep = dist <= margin
            dx.append(gx[keep])
            dy.append(gy[keep])
            layer.append(np.full(int(keep.sum()), k))
            # Cells that can overlap the patch wherever in its cell the patch centre lies.
            reach_cell = cell * 1.5 + half_diag * math.sin(0.5 * _HEADING_BIN_RAD)
            near.append(dist[keep] <= reach_cell)
            if keep.any():
                # A coarse element's anchor lies up to one cell below the patch-centre cell.
                reach_cells = int(max(np.abs(gx[keep]).max(), np.abs(gy[keep]).max())) + 1
                half_extent = max(half_extent, reach_cells << int(level))
        lay = np.concatenate(layer).astype(np.int64)
        sdx = np.concatenate(dx).astype(np.int64)
        sdy = np.concatenate(dy).astype(np.int64)
        cell_of_element = grid.layer_cell_m[lay]
        st = _Stencil(
            dx=sdx,
            dy=sdy,
            layer=lay,
            depth_m=grid.layer_depth_m[lay].astype(np.float32),
            offset_x_m=(sdx * cell_of_element).astype(np.float32),
            offset_y_m=(sdy * cell_of_element).astype(np.float32),
            valid=np.ones(len(lay), dtype=np.float32),
            near=np.concatenate(near),
            half_extent_cells=half_extent,
        ).padded(-(-len(lay) // _PAD_QUANTUM) * _PAD_QUANTUM)
        self._stencils[key] = st
        return st

    def contact_patch(self, sinkage_m: NDArray) -> tuple[NDArray, NDArray]:
        """
        Contact length and forward offset of the patch centre at a sinkage.

        The patch is the deflected tire's flat chord ``2 sqrt(delta (2R - delta))``
        plus the front arc entering the rut, ``sqrt(z (2R - z))``, which also
        moves the patch centre forward by half its length.

        Returns
        -------
        tuple of numpy.ndarray
            (contact length [m], forward offset of the patch centre [m]).
        """
        z = np.clip(sinkage_m, 0.0, self._radius_m)
        front = np.sqrt(z * (2.0 * self._radius_m - z))
        return self._flat_length_m + front, 0.5 * front

    # --- the step ------------------------------------------------------------------
    def step(self, dt_s: float, wheels: WheelStates) -> StepResult:
        """
        Advance the soil by ``dt_s`` under the given wheel states.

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
            On a non-positive or non-finite step, or wheel states of the wrong
            shape or not finite. The state is unchanged then.
        """
        dt = float(dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ModelError(f"step length must be a positive number of seconds, got {dt_s!r}")
        n = self._n
        x, y, heading, vx, vy, spin, yaw_rate = wheels.as_arrays(n)
        grid = self._grid
        res = grid.resolution_m
        law = self._law
        t0 = self._time_s
        t1 = t0 + dt

        length, offset = self.contact_patch(self._sinkage)
        width = self._width_m
        area = length * width
        pressure = self._wheel_load_n / area
        c, s = np.cos(heading), np.sin(heading)
        pcx = x + offset * c
        pcy = y + offset * s

        # Elements in reach of every wheel, one stencil per (heading, length) bin, as
        # (wheels, elements) arrays so that per-wheel values broadcast as columns.
        hbin = (np.mod(heading, math.pi) // _HEADING_BIN_RAD).astype(np.int64) % int(
            round(math.pi / _HEADING_BIN_RAD)
        )
        lbin = np.ceil(length / _LENGTH_QUANTUM_M).astype(np.int64)
        st = self._stencil_set(hbin, lbin)
        depth = st.depth_m
        valid = st.valid
        ccx, ccy = grid.cell_of(pcx, pcy)
        topo = self._topology(st, ccx, ccy)
        elem, rep, unique, u_elem = topo.elem, topo.rep, topo.unique, topo.u_elem

        # Element positions in each patch frame: small numbers, so float32 is exact enough.
        # base_*[w, level]: centre of the patch-centre cell of that level, from the patch centre.
        f32 = np.float32
        cell = res * 2.0 ** np.arange(st.n_levels)
        base_x = (((ccx[:, None] >> np.arange(st.n_levels)) + 0.5) * cell - pcx[:, None]).astype(f32)
        base_y = (((ccy[:, None] >> np.arange(st.n_levels)) + 0.5) * cell - pcy[:, None]).astype(f32)
        ex = base_x.reshape(-1).take(st.level_index) + st.offset_x_m
        ey = base_y.reshape(-1).take(st.level_index) + st.offset_y_m
        cw = c.astype(f32)[:, None]
        sw = s.astype(f32)[:, None]
        xi = cw * ex + sw * ey
        eta = cw * ey - sw * ex
        col = lambda a: np.asarray(a, dtype=f32)[:, None]  # noqa: E731 - per-wheel column
        if self._cerruti:
            # The soil carries the reaction of the forces the tire receives.
            tx, ty = -self._force_x / area, -self._force_y / area
        else:
            tx = ty = np.zeros(n)
        if self._concentration == 3.0:
            sigma = physics.patch_sigma_z(col(pressure), col(tx), col(ty), col(length),
                                          f32(width), xi, eta, depth)
        else:
            sigma = self._froehlich_stress(pressure, length, width, xi, eta, depth)
            sigma = sigma + physics.patch_sigma_z(0.0, col(tx), col(ty), col(length),
                                                  f32(width), xi, eta, depth)
        sigma = (sigma * valid).ravel().astype(np.float64)

        # Stresses of several wheels on one element add up.
        n_pairs = len(elem)
        sigma_total = np.bincount(rep, sigma, minlength=n_pairs)
        u_sigma = sigma_total.take(unique)

        rows = grid.gather_rows(u_elem)
        grid.relax_rows(rows, t0, law.time_constant_s)
        rho_old = rows[:, 0].copy()
        rho_new, plastic_new, max_new = physics.compaction_step(
            rho_old, rows[:, 1], rows[:, 2], u_sigma, dt, law
        )
        rows[:, 0] = rho_new
        rows[:, 1] = plastic_new
        rows[:, 2] = max_new
        rows[:, 3] = t1
        grid.scatter_rows(u_elem, rows)
        volume = topo.u_volume_factor / rho_old
        u_power = physics.compaction_power_w(u_sigma, rho_old, rho_new, volume, dt)

        # Each wheel is charged the power of an element in proportion to its stress there.
        positive = np.maximum(sigma, 0.0)
        positive_total = np.bincount(rep, positive, minlength=n_pairs)
        # Where no wheel compresses an element its power is zero too, so 0 / tiny = 0.
        per_stress = u_power / np.maximum(positive_total.take(unique), 1e-300)
        p_compaction = (per_stress.take(topo.inverse) * positive).reshape(n, -1).sum(axis=1)

        # Sinkage: the compression of the soil under each patch, layer by layer the mean of
        # the cells weighted by the share of each cell inside the patch (a box filter), so
        # that it does not jump as cells enter and leave a patch at an oblique heading.
        near = st.near_patch
        inv_cell = st.inv_cell_m.reshape(-1).take(near)
        half_length = np.repeat(0.5 * length.astype(f32), xi.shape[1]).take(near)
        cover = (np.clip(0.5 + (half_length - np.abs(xi.reshape(-1).take(near))) * inv_cell, 0.0, 1.0)
                 * np.clip(0.5 + (f32(0.5 * width) - np.abs(eta.reshape(-1).take(near))) * inv_cell,
                           0.0, 1.0))
        inside = np.flatnonzero(cover)
        where = near.take(inside)
        weight = cover.take(inside).astype(np.float64)
        compression = grid.compression_m(st.thickness_m.reshape(-1).take(where),
                                         rho_new.take(topo.inverse.take(where)))
        bins = st.owner_layer.reshape(-1).take(where)
        n_bins = n * grid.n_layers
        covered = np.bincount(bins, weight, minlength=n_bins)
        per_layer = np.bincount(bins, compression * weight, minlength=n_bins) / np.maximum(
            covered, 1e-12)
        sinkage = per_layer.reshape(n, grid.n_layers).sum(axis=1)

        result = self._wheel_forces(dt, t1, sinkage, vx, vy, spin, yaw_rate, p_compaction)
        result.extras.update(
            n_elements=int(len(unique)), n_pairs=int(n_pairs),
            stress_pairs=(xi, eta, depth, pressure, length, sigma.reshape(n, -1), valid),
        )
        self._time_s = t1
        self._sinkage = sinkage
        return result

    def _froehlich_stress(self, pressure, length, width, xi, eta, depth) -> NDArray:
        """Eq. 1 with Froehlich's factor has no closed rectangle form: midpoint rule, 8 x 4."""
        nx, ny = 8, 4
        u = (np.arange(nx) + 0.5) / nx - 0.5
        v = (np.arange(ny) + 0.5) / ny - 0.5
        share = (pressure * length * width / (nx * ny))[:, None]
        total = np.zeros(xi.shape)
        for a in u:
            for b in v:
                r = np.hypot(xi - a * length[:, None], eta - b * width)
                total += physics.boussinesq_sigma_z(share, r, depth, self._concentration)
        return total

    def _topology(self, st: _StencilSet, ccx: NDArray, ccy: NDArray) -> _Topology:
        """
        Element indices of the stencils at these cells, and which pairs share an element.

        Kept while no wheel changes cell or bin: at a 1 kHz step a wheel at 3 m/s
        stays in a 5 cm cell for about 16 steps.
        """
        grid = self._grid
        key = (self._stack_key, ccx.tobytes(), ccy.tobytes(), grid.generation)
        if key == self._topology_key:
            return self._topology_cache
        t = grid.tile_cells
        half = st.half_extent_cells
        # A coarse layer's element lives at its cell's anchor column.
        cx = ((ccx[:, None] >> st.level) + st.dx) << st.level
        cy = ((ccy[:, None] >> st.level) + st.dy) << st.level
        elem = grid.element_index(
            cx, cy, st.layer,
            (ccx - half) // t, (ccy - half) // t, (ccx + half) // t, (ccy + half) // t,
        ).ravel()
        order = np.arange(len(elem))
        scratch = grid.scratch.reshape(-1)
        scratch[elem] = order
        rep = scratch.take(elem)
        unique = np.flatnonzero(rep == order)
        position = np.zeros(len(elem), dtype=np.int64)
        position[unique] = np.arange(len(unique))
        topo = _Topology(
            elem=elem, rep=rep, unique=unique, u_elem=elem.take(unique),
            inverse=position.take(rep),
            u_volume_factor=st.volume_factor.reshape(-1).take(unique),
        )
        self._topology_key = key
        self._topology_cache = topo
        return topo

    def _stencil_set(self, hbin: NDArray, lbin: NDArray) -> _StencilSet:
        """The stacked stencils for these bins; the last set is kept (bins change rarely)."""
        key = (hbin.tobytes(), lbin.tobytes())
        if key != self._stack_key:
            stencils = [self._stencil(int(h), int(k)) for h, k in zip(hbin, lbin)]
            self._stack = _StencilSet.stack(stencils, self._grid)
            self._stack_key = key
        return self._stack

    def _wheel_forces(self, dt, t1, sinkage, vx, vy, spin, yaw_rate, p_compaction) -> StepResult:
        n = self._n
        load = np.full(n, self._wheel_load_n)
        length, _ = self.contact_patch(sinkage)
        area = length * self._width_m
        c, phi, k, gamma = self._cohesion_pa, self._phi_rad, self._k_m, self._gamma
        speed = np.abs(vx)

        # Longitudinal shear: Janosi-Hanamoto thrust at the wheel's slip (Eq. 4).
        v_wheel = spin * self._rolling_radius_m
        slip_velocity = v_wheel - vx
        scale = np.maximum(np.maximum(np.abs(v_wheel), speed), 1e-3)
        slip = slip_velocity / scale
        thrust = physics.janosi_hanamoto_thrust(load, area, length, slip, c, phi, k)
        p_shear_long = np.abs(thrust * slip_velocity)

        # Longitudinal bulldozing of the wedge above the tangent failure plane (Eqs. 5-6).
        wedge = physics.longitudinal_wedge_height(sinkage, self._radius_m, phi)
        f_bulldoze = physics.passive_bulldozing_force(self._width_m, wedge, gamma, c, phi)
        p_long_bulldoze = f_bulldoze * speed

        # Compaction resistance from the power balance: P = F v.
        moving = speed >= self._min_speed
        f_compaction = np.divide(p_compaction, speed, out=np.zeros(n), where=moving)

        # Turning: centripetal demand against shear plus lateral bulldozing (Section 3.2).
        demand = load * vx * yaw_rate / physics.STANDARD_GRAVITY_M_S2
        cap_shear = physics.lateral_shear_capacity_n(load, area, c, phi)
        cap_bulldoze = physics.lateral_bulldozing_capacity_n(length, sinkage, gamma, c, phi)
        capacity = cap_shear + cap_bulldoze
        utilisation = np.abs(demand) / capacity
        carried = np.minimum(np.abs(demand), capacity)
        displacement = physics.lateral_displacement_m(
            np.minimum(carried, _SLIDE_FRACTION * capacity), capacity, k
        )
        p_lateral = physics.lateral_power_w(carried, displacement, vx, length)
        p_lat_bulldoze = p_lateral * cap_bulldoze / capacity
        p_shear = p_shear_long + p_lateral * cap_shear / capacity

        direction = np.sign(vx)
        force_x = thrust - direction * (f_compaction + f_bulldoze * moving)
        force_y = np.sign(demand) * carried
        powers = np.stack((p_compaction, p_long_bulldoze, p_lat_bulldoze, p_shear), axis=1)
        self._energy += powers * dt
        self._force_x = force_x
        self._force_y = force_y
        power = powers.sum(axis=1)
        energy = self._energy.sum(axis=1)

        mean_yaw = float(yaw_rate.sum()) / n
        mean_speed = float(speed.sum()) / n
        radius = mean_speed / abs(mean_yaw) if abs(mean_yaw) > 1e-9 else math.inf
        reserve = float((capacity / load).min())
        vmax = self._vehicle_max_speed
        if math.isfinite(radius):
            vmax = min(vmax, math.sqrt(physics.STANDARD_GRAVITY_M_S2 * radius * reserve))
        return StepResult(
            time_s=t1,
            wheel_names=self.wheel_names,
            sinkage_m=sinkage,
            force_x_n=force_x,
            force_y_n=force_y,
            force_z_n=load,
            torque_n_m=thrust * self._rolling_radius_m,
            power_w=power,
            power_compaction_w=p_compaction,
            power_longitudinal_bulldozing_w=p_long_bulldoze,
            power_lateral_bulldozing_w=p_lat_bulldoze,
            power_shear_w=p_shear,
            energy_j=energy,
            slip=slip,
            lateral_displacement_m=displacement,
            contact_length_m=length,
            energy_by_mechanism_j=self._energy.copy(),
            total_power_w=float(power.sum()),
            total_energy_j=float(energy.sum()),
            max_turning_speed_m_s=float(vmax),
            slide_out_margin=float(1.0 - utilisation.max()),
            turn_radius_m=float(min(radius, 1e9)),
        )

    def zero_result(self) -> StepResult:
        """A result with zero forces and power at the current sinkage and energy (stale inputs)."""
        n = self._n
        zeros = np.zeros(n)
        length, _ = self.contact_patch(self._sinkage)
        energy = self._energy.sum(axis=1)
        return StepResult(
            time_s=self._time_s, wheel_names=self.wheel_names, sinkage_m=self._sinkage.copy(),
            force_x_n=zeros, force_y_n=zeros.copy(), force_z_n=zeros.copy(),
            torque_n_m=zeros.copy(), power_w=zeros.copy(), power_compaction_w=zeros.copy(),
            power_longitudinal_bulldozing_w=zeros.copy(), power_lateral_bulldozing_w=zeros.copy(),
            power_shear_w=zeros.copy(), energy_j=energy, slip=zeros.copy(),
            lateral_displacement_m=zeros.copy(), contact_length_m=length,
            energy_by_mechanism_j=self._energy.copy(), total_power_w=0.0,
            total_energy_j=float(energy.sum()), max_turning_speed_m_s=self._vehicle_max_speed,
            slide_out_margin=1.0, turn_radius_m=1e9,
        )
