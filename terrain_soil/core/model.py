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

import numba
import numpy as np
from numpy.typing import NDArray

from terrain_soil import physics
from terrain_soil.core.params import ParamError, SCHEMA, TerrainParams
from terrain_soil.core.grid import SoilGrid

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
        """Vehicle outputs as a float64 array in :data:`VEHICLE_FIELDS` order (read-only)."""
        row = self.extras.get("_vehicle_row")
        if row is None:
            row = np.array([getattr(self, f) for f in VEHICLE_FIELDS], dtype=np.float64)
            row.flags.writeable = False
            self.extras["_vehicle_row"] = row
        return row


_PAD_QUANTUM = 16

#: The fields of one stencil entry, and their types: its cell offset and layer, and the
#: constants of that layer.
_ENTRY = np.dtype([
    ("dx", np.int64), ("dy", np.int64), ("layer", np.int64), ("level", np.int64),
    ("depth_m", np.float32), ("offset_x_m", np.float32), ("offset_y_m", np.float32),
    ("valid", np.float32), ("inv_cell_m", np.float32), ("near", np.bool_),
    ("thickness_m", np.float64), ("volume_factor", np.float64),
])


@dataclass(frozen=True)
class _Stencil:
    """
    Elements (relative to the patch-centre cell) within reach of one patch shape.

    ``fields`` holds one array per :data:`_ENTRY` field, an entry per element;
    ``pad`` the values that fill a row up to a longer capacity: the first element
    with ``valid`` = 0 and ``near`` False, so that it adds nothing.
    """

    fields: dict[str, NDArray]
    pad: dict[str, Any]
    half_extent_cells: int

    def __len__(self) -> int:
        return len(self.fields["dx"])


class _StencilSet:
    """
    The stencils of all wheels as (wheels, capacity) arrays, one per :data:`_ENTRY`
    field, and the flat indices of the entries near each patch.

    A wheel whose bin changes has its row replaced in place (:meth:`set_rows`); only
    a stencil longer than the capacity makes a new set.
    """

    def __init__(self, stencils: list[_Stencil], grid: SoilGrid, capacity: int) -> None:
        n = len(stencils)
        self.capacity = capacity
        self._n_layers = grid.n_layers
        self._rows = np.arange(n)[:, None]
        for name in _ENTRY.names:
            setattr(self, name, np.empty((n, capacity), dtype=_ENTRY[name]))
        self.half_extent_cells = np.zeros(n, dtype=np.int64)
        self.set_rows(list(range(n)), stencils)

    def set_rows(self, rows: list[int], stencils: list[_Stencil]) -> None:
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
class _Topology:
    """The distinct soil elements of every (wheel, stencil entry) pair."""

    unique: NDArray
    u_elem: NDArray
    inverse: NDArray
    u_volume_factor: NDArray
    u_thickness_m: NDArray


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
        self._stack_keys: list[tuple[int, int]] | None = None
        self._stack_version = 0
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
        self._load_n = np.full(self._n, p.wheel_load_n)
        self._load_n.flags.writeable = False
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
        self._stack_keys = None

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
        """The elements within reach of a patch of this (heading, length) bin (kept)."""
        key = (heading_bin, length_bin)
        st = self._stencils.get(key)
        if st is not None:
            return st
        grid = self._grid
        half_l = 0.5 * length_bin * _LENGTH_QUANTUM_M
        half_b = 0.5 * self._width_m
        angle = (heading_bin + 0.5) * _HEADING_BIN_RAD
        sdx, sdy, lay, near, half_extent = _stencil_cells(
            half_l, half_b, math.cos(angle), math.sin(angle), math.sin(0.5 * _HEADING_BIN_RAD),
            self._params["grid.reach_depth_ratio"], grid.layer_depth_m, grid.layer_cell_m,
            grid.layer_level)
        cell = grid.layer_cell_m[lay]
        values = {
            "dx": sdx, "dy": sdy, "layer": lay, "level": grid.layer_level[lay],
            "depth_m": grid.layer_depth_m[lay], "offset_x_m": sdx * cell, "offset_y_m": sdy * cell,
            "valid": 1.0, "inv_cell_m": 1.0 / cell, "near": near,
            "thickness_m": grid.layer_thickness_m[lay],
            "volume_factor": grid.layer_thickness_m[lay] * cell * cell * grid.initial_density_kg_m3,
        }
        # Padded to a multiple of the quantum: stencils of neighbouring bins then have one
        # length, and the set's capacity rarely has to change. Padding repeats the first
        # element with valid = 0 and near False, so that it adds nothing.
        n, capacity = len(lay), -(-len(lay) // _PAD_QUANTUM) * _PAD_QUANTUM
        fields, pad = {}, {}
        for name, v in values.items():
            a = np.empty(capacity, dtype=_ENTRY[name])
            a[:n] = v
            pad[name] = {"valid": 0.0, "near": False}.get(name, a[0])
            a[n:] = pad[name]
            fields[name] = a
        st = _Stencil(fields=fields, pad=pad, half_extent_cells=half_extent)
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
        unique, u_elem, inverse = topo.unique, topo.u_elem, topo.inverse

        # Element positions in each patch frame: small numbers, so float32 is exact enough.
        f32 = np.float32
        xi, eta = _patch_frame(ccx, ccy, pcx, pcy, c, s, st.level, st.offset_x_m, st.offset_y_m, res)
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
        n_elements = len(unique)
        u_sigma = np.bincount(inverse, sigma, minlength=n_elements)

        rho_old, plastic_old, max_old = grid.gather(u_elem, t0, law.time_constant_s)
        rho_new, plastic_new, max_new = physics.compaction_step(
            rho_old, plastic_old, max_old, u_sigma, dt, law
        )
        grid.scatter(u_elem, rho_new, plastic_new, max_new, t1)
        volume = topo.u_volume_factor / rho_old
        u_power = physics.compaction_power_w(u_sigma, rho_old, rho_new, volume, dt)

        # Each wheel is charged the power of an element in proportion to its stress there.
        p_compaction = _share_power(sigma, inverse, u_power, n)

        # Sinkage: the compression of the soil under each patch, layer by layer the mean of
        # the cells weighted by the share of each cell inside the patch (a box filter), so
        # that it does not jump as cells enter and leave a patch at an oblique heading.
        u_compression = grid.compression_m(topo.u_thickness_m, rho_new)
        sinkage = _covered_sinkage(
            st.near_patch, xi.reshape(-1), eta.reshape(-1), st.inv_cell_m.reshape(-1),
            0.5 * length, 0.5 * width, st.owner_layer.reshape(-1), inverse, u_compression,
            n, grid.n_layers)

        result = self._wheel_forces(dt, t1, sinkage, vx, vy, spin, yaw_rate, p_compaction)
        result.extras.update(
            n_elements=int(n_elements), n_pairs=int(inverse.size),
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
        key = (self._stack_version, ccx.tobytes(), ccy.tobytes(), grid.generation)
        if key == self._topology_key:
            return self._topology_cache
        u_elem, unique, inverse = grid.stencil_elements(
            ccx, ccy, st.level, st.dx, st.dy, st.layer, st.half_extent_cells)
        topo = _Topology(
            unique=unique, u_elem=u_elem, inverse=inverse,
            u_volume_factor=st.volume_factor.reshape(-1).take(unique),
            u_thickness_m=st.thickness_m.reshape(-1).take(unique),
        )
        self._topology_key = key
        self._topology_cache = topo
        return topo

    def _stencil_set(self, hbin: NDArray, lbin: NDArray) -> _StencilSet:
        """The stacked stencils for these bins; rows of wheels whose bin changed are replaced."""
        keys = list(zip(hbin.tolist(), lbin.tolist()))
        old = self._stack_keys
        if keys == old:
            return self._stack
        stencils = [self._stencil(h, k) for h, k in keys]
        longest = max(len(st) for st in stencils)
        if old is None or longest > self._stack.capacity:
            self._stack = _StencilSet(stencils, self._grid, longest)
        else:
            changed = [w for w, (a, b) in enumerate(zip(keys, old)) if a != b]
            self._stack.set_rows(changed, [stencils[w] for w in changed])
        self._stack_keys = keys
        self._stack_version += 1
        return self._stack

    def _wheel_forces(self, dt, t1, sinkage, vx, vy, spin, yaw_rate, p_compaction) -> StepResult:
        n = self._n
        load = self._load_n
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
        powers = np.empty((n, len(MECHANISMS)))
        powers[:, 0] = p_compaction
        powers[:, 1] = p_long_bulldoze
        powers[:, 2] = p_lat_bulldoze
        powers[:, 3] = p_shear
        self._energy += powers * dt
        self._force_x = force_x
        self._force_y = force_y
        power = powers.sum(axis=1)
        energy = self._energy.sum(axis=1)

        mean_yaw = float(yaw_rate.sum()) / n
        mean_speed = float(speed.sum()) / n
        radius = mean_speed / abs(mean_yaw) if abs(mean_yaw) > 1e-9 else math.inf
        vmax = self._vehicle_max_speed
        if math.isfinite(radius):
            # The wheel with the least lateral reserve slides out first.
            vmax = min(vmax, float(physics.max_turning_speed_m_s(radius, capacity, load).min()))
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


# --- compiled bookkeeping ------------------------------------------------------------
@numba.njit("Tuple((int64[:], int64[:], int64[:], boolean[:], int64))(float64, float64, float64, "
            "float64, float64, float64, float64[:], float64[:], int64[:])", cache=True, nogil=True)
def _stencil_cells(half_length, half_width, cos_heading, sin_heading, sin_half_bin, reach_ratio,
                   layer_depth, layer_cell, layer_level):  # pragma: no cover - compiled
    """
    The cells of every layer within reach of a patch of one (heading, length) bin.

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
        margin = reach_ratio * layer_depth[k] + half_diag * sin_half_bin + layer_cell[k] * math.sqrt(0.5)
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


# Element positions and sums over the (wheel, stencil entry) pairs into elements and
# wheels. No physics here: the stresses, the compaction law and the power come from
# terrain_soil.physics (NumPy); these loops only place and add up, which NumPy would do
# in a dozen passes over arrays too small to amortize them.

@numba.njit("UniTuple(float32[:, :], 2)(int64[:], int64[:], float64[:], float64[:], float64[:], "
            "float64[:], int64[:, :], float32[:, :], float32[:, :], float64)", cache=True, nogil=True)
def _patch_frame(cell_x, cell_y, centre_x, centre_y, cos_heading, sin_heading, level,
                 offset_x, offset_y, resolution):  # pragma: no cover - compiled
    """
    Every stencil element's position in its patch frame (xi along the heading, eta
    to its left) [m]: the centre of the element's cell, from the patch centre.

    The cell of the patch centre, a whole number of cells of each layer from the
    world origin, is taken in float64 relative to the patch centre; the small
    remainder and the stencil offsets are float32.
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


@numba.njit("float64[:](float64[:], int64[:], float64[:], int64)", cache=True, nogil=True)
def _share_power(sigma, inverse, u_power, n_wheels):  # pragma: no cover - compiled
    """Per-wheel share of the elements' compaction power, in proportion to each wheel's
    compressive stress on the element; an element no wheel compresses gives nothing."""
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


@numba.njit("float64[:](int64[:], float32[:], float32[:], float32[:], float64[:], float64, int64[:], "
            "int64[:], float64[:], int64, int64)", cache=True, nogil=True)
def _covered_sinkage(near, xi, eta, inv_cell, half_length, half_width, owner_layer, inverse,
                     u_compression, n_wheels, n_layers):  # pragma: no cover - compiled
    """
    Sinkage of each wheel: per layer, the mean compression of the cells near its patch
    weighted by the share of each cell inside the patch, summed over the layers.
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
