"""
The paper's Section 4 scenarios, computed with :mod:`terrain_soil.physics`.

Four scenarios, each of which only sets up a loading history or a sweep and
leaves every equation to a physics function:

- a 1 cm^3 soil element 5 cm below the centreline of the four tires of one side
  of the Stryker (Figs. 5-8): Boussinesq stress of each contact patch
  (:func:`~terrain_soil.physics.rectangle_sigma_z`), superposed as the vehicle
  passes, integrated by :func:`~terrain_soil.physics.compaction_step`;
- the lateral displacement, power and slide-out speed of a turning tire
  (Figs. 9-12, :mod:`terrain_soil.physics.turning`);
- the longitudinal bulldozing power of one tire (Figs. 13-14,
  :mod:`terrain_soil.physics.bulldozing`);
- the semi-empirical motion resistance it is meant to replace
  (:mod:`terrain_soil.physics.semi_empirical`) beside the grid model's.

``terrain-soil-paper OUT_DIR [--params YAML] [--calibrate]`` writes the table
of each number the paper reports beside the model's (``paper_table.md``), the
same rows as CSV (``paper_results.csv``) and one PNG per figure. The readings
chosen for the paper's ambiguous percentages are documented in
``docs/paper_reproduction.md``.

References
----------
.. [1] The source paper: "A physics-based, deformable soil model for estimating a
   military vehicle's power/energy requirements", Sections 3-4, Tables 1-2.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrain_soil import physics
from terrain_soil.core.model import TerrainModel, compaction_law, wheel_states_from_vehicle
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.physics import semi_empirical

__all__ = [
    "CalibrationCandidate",
    "ElementHistory",
    "ElementLoading",
    "ElementPasses",
    "FIGURE_FILES",
    "LateralSweep",
    "PassStatistics",
    "PaperResults",
    "TableRow",
    "calibrate",
    "compaction_law",
    "contact_length_m",
    "element_history",
    "element_loading",
    "element_passes",
    "integrate_element",
    "lateral_sinkage_sweep",
    "lateral_sweep",
    "longitudinal_bulldozing_power_w",
    "longitudinal_onset_m",
    "main",
    "markdown_table",
    "motion_resistance_comparison",
    "pass_statistics",
    "run_paper",
    "write_outputs",
]

#: Depth of the soil element below the undisturbed surface (paper 4.1) [m].
ELEMENT_DEPTH_M = 0.05
#: Volume of the soil element, 1 cm^3 (paper 4.1) [m^3].
ELEMENT_VOLUME_M3 = 1e-6
#: Travel of the vehicle per step of the element integration, 1 ms at 1.5 m/s and
#: 0.25 ms at 6 m/s; halving it changes the final densities by < 0.01 % [m].
ELEMENT_STEP_M = 1.5e-3
#: A tire starts and ends this far from the element; its stress there is < 1e-4 of the peak [m].
ELEMENT_APPROACH_M = 1.5
#: Time after the last tire has left, five deformation time constants: rebound is complete [s].
ELEMENT_SETTLE_S = 1.0
#: Speed of Figs. 5-6 [m/s].
ELEMENT_SPEED_M_S = 3.0
#: Speeds of Figs. 7, 9, 10 and 13 [m/s].
SPEEDS_M_S = (1.5, 3.0, 6.0)
#: Degrees of saturation of Fig. 8 [%].
SATURATIONS_PCT = (30.0, 50.0, 70.0)
#: Speed of Fig. 8 [m/s].
SATURATION_SPEED_M_S = 1.5
#: Turning radii of Figs. 9, 10 and 12 [m].
TURN_RADII_M = np.arange(5.0, 100.0 + 0.25, 0.5)
#: Constant tire sinkage of Figs. 9, 10 and 12 [m].
LATERAL_SINKAGE_M = 0.05
#: Speed and turning radius of Fig. 11 [m/s], [m].
SINKAGE_SWEEP_SPEED_M_S = 3.0
SINKAGE_SWEEP_RADIUS_M = 30.0
#: Sinkages (rut depths) of Figs. 11, 13 and 14 [m].
RUT_DEPTHS_M = np.linspace(0.0, 0.30, 601)
#: Friction angles of the sensitivity study, Fig. 14 (cohesion kept at Table 2's) [deg].
FRICTION_ANGLES_DEG = (12.0, 17.0, 22.0, 27.0)
#: Speed of Fig. 14, not stated in the paper [m/s].
SENSITIVITY_SPEED_M_S = 3.0
#: Rut depth at which the speed and friction-angle effects are read off [m].
READ_DEPTH_M = 0.20
#: Straight run of the grid model for its motion resistance: speed [m/s], length [s],
#: step [s] and averaging window at its end [s].
RESISTANCE_SPEED_M_S = 3.0
RESISTANCE_DURATION_S = 4.0
RESISTANCE_DT_S = 0.01
RESISTANCE_AVERAGE_S = 1.0
#: Densities above this are not plausible for a compacted CL soil 5 cm deep [g/cm^3].
PLAUSIBLE_DENSITY_G_CM3 = 1.9
#: The calibration keeps only parameter sets whose density rise per pass shrinks by at
#: least 5 % from pass to pass at every speed: the paper's trend, with a visible margin [-].
RISE_RATIO_LIMIT = 0.95

#: PNG files written by :func:`write_outputs`, one per figure.
FIGURE_FILES = (
    "fig05_density.png",
    "fig06_power.png",
    "fig07_speed.png",
    "fig08_saturation.png",
    "fig09_lateral_displacement.png",
    "fig10_lateral_power.png",
    "fig11_displacement_vs_sinkage.png",
    "fig12_max_speed.png",
    "fig13_longitudinal_bulldozing.png",
    "fig14_friction_angle.png",
    "fig_vti_comparison.png",
)
TABLE_FILE = "paper_table.md"
RESULTS_FILE = "paper_results.csv"
CALIBRATION_FILE = "calibration.csv"

#: Single-element results of the paper (Section 4.1) the calibration aims at, in the
#: readings of docs/paper_reproduction.md [%].
CALIBRATION_TARGETS_PCT = {
    "density_change_growth_pct": 14.0,
    "peak_power_drop_pct": -27.0,
    "final_density_change_3_pct": -2.9,
    "final_density_change_6_pct": -4.8,
    "final_density_change_s50_pct": 3.6,
    "final_density_change_s70_pct": 7.4,
}


# --- shared geometry and soil law --------------------------------------------------------
def contact_length_m(params: TerrainParams, sinkage_m: ArrayLike) -> NDArray[np.float64]:
    """
    Contact length of a tire at a sinkage, as the grid model computes it.

    Parameters
    ----------
    params : TerrainParams
        Tire radius and deflection.
    sinkage_m : array_like
        Sinkage z [m].

    Returns
    -------
    numpy.ndarray
        Deflected chord ``2 sqrt(delta (2R - delta))`` plus the front arc in the rut [m].
    """
    z = np.asarray(sinkage_m, dtype=float)
    length, _ = TerrainModel(params).contact_patch(np.atleast_1d(z))
    return length.reshape(z.shape)


# --- single element (Figs. 5-8) ----------------------------------------------------------
@dataclass(frozen=True)
class ElementLoading:
    """
    Vertical stress history of the soil element as the tires of one side pass.

    Attributes
    ----------
    time_s : numpy.ndarray
        Sample times, step ``dt_s`` [s].
    stress_pa : numpy.ndarray
        Superposed vertical stress of all tires at the element [Pa].
    arrival_s : numpy.ndarray
        Time each tire's patch centre is above the element, front tire first [s].
    pass_end_index : numpy.ndarray
        Index of the last sample of each pass; a pass ends half-way between two
        tire arrivals, the last at the end of the history [-].
    dt_s : float
        Step [s].
    speed_m_s : float
        Travel speed [m/s].
    contact_length_m : float
        Patch length [m].
    pressure_pa : float
        Uniform contact pressure of each tire [Pa].
    """

    time_s: NDArray
    stress_pa: NDArray
    arrival_s: NDArray
    pass_end_index: NDArray
    dt_s: float
    speed_m_s: float
    contact_length_m: float
    pressure_pa: float


def element_loading(
    params: TerrainParams,
    speed_m_s: float,
    *,
    depth_m: float = ELEMENT_DEPTH_M,
    dt_s: float | None = None,
) -> ElementLoading:
    """
    Stress history of an element on the centreline of one side's tires (paper 4.1).

    One tire per axle station (``vehicle.wheel_x_m``), each carrying the vehicle
    weight over the number of wheels on a uniformly loaded rectangle of the
    zero-sinkage contact length and the tire width. The vehicle passes at
    constant speed; the stresses of all tires add up.

    Parameters
    ----------
    params : TerrainParams
        Vehicle and tire parameters.
    speed_m_s : float
        Travel speed, > 0 [m/s].
    depth_m : float, default 0.05
        Depth of the element [m].
    dt_s : float, optional
        Sample step; by default the time to travel ``ELEMENT_STEP_M`` [s].

    Returns
    -------
    ElementLoading
    """
    dt_s = ELEMENT_STEP_M / speed_m_s if dt_s is None else dt_s
    model = TerrainModel(params)
    length, offset = (float(a[0]) for a in model.contact_patch(np.zeros(1)))
    width = params["vehicle.tire_width_m"]
    pressure = params.wheel_load_n / (length * width)
    stations = np.unique(np.asarray(params["vehicle.wheel_x_m"], dtype=float))[::-1]
    behind_front_m = stations[0] - stations
    duration = (2.0 * ELEMENT_APPROACH_M + behind_front_m[-1]) / speed_m_s + ELEMENT_SETTLE_S
    time_s = np.arange(int(math.ceil(duration / dt_s)) + 1) * dt_s
    stress = np.zeros_like(time_s)
    for behind in behind_front_m:
        # Patch centre relative to the element, along the direction of travel.
        centre = speed_m_s * time_s - ELEMENT_APPROACH_M - behind + offset
        stress += physics.rectangle_sigma_z(pressure, length, width, -centre, 0.0, depth_m)
    arrival = (ELEMENT_APPROACH_M + behind_front_m - offset) / speed_m_s
    boundaries = 0.5 * (arrival[1:] + arrival[:-1])
    pass_end = np.append(np.searchsorted(time_s, boundaries) - 1, len(time_s) - 1)
    return ElementLoading(time_s, stress, arrival, pass_end, dt_s, speed_m_s, length, pressure)


def _element_samples(
    stress_pa: NDArray,
    dt_s: float,
    law: physics.CompactionLaw,
    initial_density_kg_m3: float,
    volume_m3: float,
) -> Iterator[tuple[NDArray, NDArray]]:
    """Density after, and compaction power during, each sample of a stress history."""
    shape = np.broadcast_shapes(
        *(np.shape(getattr(law, f.name)) for f in dataclasses.fields(law))
    )
    density = np.full(shape, float(initial_density_kg_m3))
    plastic = density.copy()
    # Undisturbed soil has carried the reference stress, as the soil grid starts.
    max_stress = np.broadcast_to(np.asarray(law.reference_stress_pa, dtype=float), shape).copy()
    for sigma in stress_pa:
        previous = density
        density, plastic, max_stress = physics.compaction_step(
            density, plastic, max_stress, sigma, dt_s, law
        )
        yield density, physics.compaction_power_w(sigma, previous, density, volume_m3, dt_s)


def integrate_element(
    stress_pa: NDArray,
    dt_s: float,
    law: physics.CompactionLaw,
    initial_density_kg_m3: float,
    *,
    volume_m3: float = ELEMENT_VOLUME_M3,
) -> tuple[NDArray, NDArray]:
    """
    Density and compaction power of one element under a stress history.

    Starts from undisturbed soil (plastic density = density, largest earlier
    stress = the law's reference stress, as the soil grid does). The law's
    fields may be arrays, which then broadcast: one history per parameter set.

    Parameters
    ----------
    stress_pa : numpy.ndarray
        Vertical stress at each sample, shape (n,) [Pa].
    dt_s : float
        Sample step [s].
    law : terrain_soil.physics.CompactionLaw
        Soil constants (floats, or broadcastable arrays).
    initial_density_kg_m3 : float
        Undisturbed bulk density [kg/m^3].
    volume_m3 : float, default 1e-6
        Element volume [m^3].

    Returns
    -------
    tuple of numpy.ndarray
        (density after each sample [kg/m^3], power during each sample [W]),
        each of shape (n, *law shape).
    """
    samples = list(_element_samples(stress_pa, dt_s, law, initial_density_kg_m3, volume_m3))
    return np.array([d for d, _ in samples]), np.array([p for _, p in samples])


@dataclass(frozen=True)
class ElementPasses:
    """
    The element's state pass by pass: what the paper's Section 4.1 numbers are read from.

    Attributes
    ----------
    density_kg_m3 : numpy.ndarray
        Density reached under each tire, the largest of its pass, shape
        (passes, *law shape). The largest and not the last value, so that every
        pass is read in the same state: the last pass ends after a full rebound,
        the others half-way to the next tire [kg/m^3].
    peak_power_w : numpy.ndarray
        Largest compaction power of each pass, same shape [W].
    final_density_kg_m3 : numpy.ndarray
        Density once the vehicle has passed and the soil has rebounded, shape
        (*law shape) [kg/m^3].
    initial_density_kg_m3 : float
        Undisturbed density [kg/m^3].
    """

    density_kg_m3: NDArray
    peak_power_w: NDArray
    final_density_kg_m3: NDArray
    initial_density_kg_m3: float

    @property
    def density_rise_kg_m3(self) -> NDArray:
        """Rise of :attr:`density_kg_m3` in each pass, the first from undisturbed soil [kg/m^3]."""
        rho = self.density_kg_m3
        first = np.full((1, *rho.shape[1:]), self.initial_density_kg_m3)
        return np.diff(rho, axis=0, prepend=first)


@dataclass(frozen=True)
class ElementHistory:
    """
    The element's response to one pass of the vehicle, sample by sample.

    Attributes
    ----------
    loading : ElementLoading
        The stress history.
    density_kg_m3 : numpy.ndarray
        Density after each sample, shape (n, *law shape) [kg/m^3].
    power_w : numpy.ndarray
        Compaction power during each sample, same shape [W].
    initial_density_kg_m3 : float
        Undisturbed density [kg/m^3].
    """

    loading: ElementLoading
    density_kg_m3: NDArray
    power_w: NDArray
    initial_density_kg_m3: float

    @property
    def final_density_kg_m3(self) -> NDArray:
        """Density once the vehicle has passed and the soil has rebounded [kg/m^3]."""
        return self.density_kg_m3[-1]

    @property
    def passes(self) -> ElementPasses:
        """The history summarized pass by pass."""
        starts = np.concatenate(([0], self.loading.pass_end_index[:-1] + 1))
        return ElementPasses(
            density_kg_m3=np.maximum.reduceat(self.density_kg_m3, starts, axis=0),
            peak_power_w=np.maximum.reduceat(self.power_w, starts, axis=0),
            final_density_kg_m3=self.final_density_kg_m3,
            initial_density_kg_m3=self.initial_density_kg_m3,
        )


def element_history(
    params: TerrainParams,
    speed_m_s: float,
    *,
    law: physics.CompactionLaw | None = None,
    dt_s: float | None = None,
) -> ElementHistory:
    """
    Density and power of the paper's soil element as the Stryker passes (Figs. 5-8).

    Parameters
    ----------
    params : TerrainParams
        Vehicle and soil parameters.
    speed_m_s : float
        Travel speed [m/s].
    law : terrain_soil.physics.CompactionLaw, optional
        Compaction law to use instead of the one of ``params``.
    dt_s : float, optional
        Integration step; by default the time to travel ``ELEMENT_STEP_M`` [s].

    Returns
    -------
    ElementHistory
    """
    loading = element_loading(params, speed_m_s, dt_s=dt_s)
    law = compaction_law(params) if law is None else law
    rho0 = params.bulk_density_kg_m3
    density, power = integrate_element(loading.stress_pa, loading.dt_s, law, rho0)
    return ElementHistory(loading, density, power, rho0)


def element_passes(
    params: TerrainParams,
    speed_m_s: float,
    *,
    law: physics.CompactionLaw | None = None,
    dt_s: float | None = None,
) -> ElementPasses:
    """
    The element's pass-by-pass summary, without keeping its history (for parameter searches).

    Parameters
    ----------
    params : TerrainParams
        Vehicle and soil parameters.
    speed_m_s : float
        Travel speed [m/s].
    law : terrain_soil.physics.CompactionLaw, optional
        Compaction law to use instead of the one of ``params``; its fields may be
        broadcastable arrays, one element per parameter set.
    dt_s : float, optional
        Integration step; by default the time to travel ``ELEMENT_STEP_M`` [s].

    Returns
    -------
    ElementPasses
        Equal to ``element_history(...).passes``.
    """
    loading = element_loading(params, speed_m_s, dt_s=dt_s)
    law = compaction_law(params) if law is None else law
    rho0 = params.bulk_density_kg_m3
    ends = loading.pass_end_index
    densities, peaks = [], []
    pass_density = pass_power = density = None
    samples = _element_samples(loading.stress_pa, loading.dt_s, law, rho0, ELEMENT_VOLUME_M3)
    for k, (density, power) in enumerate(samples):
        pass_density = density if pass_density is None else np.maximum(pass_density, density)
        pass_power = power if pass_power is None else np.maximum(pass_power, power)
        if k == ends[len(densities)]:
            densities.append(pass_density)
            peaks.append(pass_power)
            pass_density = pass_power = None
    return ElementPasses(np.array(densities), np.array(peaks), density, rho0)


@dataclass(frozen=True)
class PassStatistics:
    """
    Per-pass statistics of the element, in the readings of the paper's Section 4.1.

    Attributes
    ----------
    density_rise_relative_pct : numpy.ndarray
        Mean over the passes of the density rise relative to the density before
        the pass, ``mean(rho_n / rho_(n-1) - 1)`` [%].
    density_change_growth_pct : numpy.ndarray
        Mean growth of the accumulated change ``drho_n = rho_n - rho_0`` from one
        pass to the next, ``mean(drho_n / drho_(n-1) - 1)``, n >= 2 [%].
    density_change_mean_pct : numpy.ndarray
        Mean over the passes of the accumulated change relative to the
        undisturbed density, ``mean(drho_n / rho_0)`` [%].
    peak_power_drop_pct : numpy.ndarray
        Mean change of the peak power from one pass to the next,
        ``mean(P_n / P_(n-1) - 1)``, n >= 2 (negative: a drop) [%].
    largest_rise_ratio : numpy.ndarray
        Largest ratio of a pass's density rise to the previous pass's; below 1
        when the rise decreases pass by pass, as the paper reports [-].

    Notes
    -----
    ``rho_n`` is the density reached under tire n (:attr:`ElementPasses.density_kg_m3`).
    """

    density_rise_relative_pct: NDArray
    density_change_growth_pct: NDArray
    density_change_mean_pct: NDArray
    peak_power_drop_pct: NDArray
    largest_rise_ratio: NDArray


def pass_statistics(passes: ElementPasses) -> PassStatistics:
    """
    The per-pass statistics of the element (see :class:`PassStatistics`).

    Parameters
    ----------
    passes : ElementPasses
        At least two passes.

    Returns
    -------
    PassStatistics
        Arrays of the law shape (0-d for a single parameter set).
    """
    rho = passes.density_kg_m3
    rho0 = passes.initial_density_kg_m3
    before = np.concatenate((np.full((1, *rho.shape[1:]), rho0), rho[:-1]))
    change = rho - rho0
    peaks = passes.peak_power_w
    rise = passes.density_rise_kg_m3
    return PassStatistics(
        density_rise_relative_pct=100.0 * np.mean(rho / before - 1.0, axis=0),
        density_change_growth_pct=100.0 * np.mean(change[1:] / change[:-1] - 1.0, axis=0),
        density_change_mean_pct=100.0 * np.mean(change / rho0, axis=0),
        peak_power_drop_pct=100.0 * np.mean(peaks[1:] / peaks[:-1] - 1.0, axis=0),
        largest_rise_ratio=np.max(rise[1:] / rise[:-1], axis=0),
    )


def _relative_pct(value: ArrayLike, base: ArrayLike) -> NDArray:
    return 100.0 * (np.asarray(value) / np.asarray(base) - 1.0)


# --- lateral bulldozing (Figs. 9-12) -----------------------------------------------------
@dataclass(frozen=True)
class LateralSweep:
    """
    Lateral force, displacement, power and slide-out speed of one turning tire.

    Attributes
    ----------
    speed_m_s : numpy.ndarray
        Speeds, shape (s,) [m/s].
    turn_radius_m : numpy.ndarray
        Turning radii, shape (r,) [m].
    sinkage_m : numpy.ndarray
        Sinkages, shape (r,) or () [m].
    demand_n, capacity_n : numpy.ndarray
        Centripetal force demand, shape (s, r), and shear + bulldozing capacity [N].
    displacement_m : numpy.ndarray
        Lateral soil displacement, ``inf`` past slide-out, shape (s, r) [m].
    power_w : numpy.ndarray
        Lateral power, ``inf`` past slide-out, shape (s, r) [W].
    max_speed_m_s : numpy.ndarray
        Slide-out speed at each radius, shape (r,) [m/s].
    """

    speed_m_s: NDArray
    turn_radius_m: NDArray
    sinkage_m: NDArray
    demand_n: NDArray
    capacity_n: NDArray
    displacement_m: NDArray
    power_w: NDArray
    max_speed_m_s: NDArray


def lateral_sweep(
    params: TerrainParams,
    speeds_m_s: ArrayLike,
    turn_radii_m: ArrayLike,
    sinkage_m: ArrayLike,
) -> LateralSweep:
    """
    One tire of a vehicle turning at constant speed and radius (paper 4.2).

    Parameters
    ----------
    params : TerrainParams
        Tire load and size, soil strength.
    speeds_m_s : array_like
        Travel speeds, shape (s,) [m/s].
    turn_radii_m : array_like
        Turning radii, shape (r,) [m].
    sinkage_m : array_like
        Tire sinkage, a scalar or one per radius [m].

    Returns
    -------
    LateralSweep
    """
    v = np.atleast_1d(np.asarray(speeds_m_s, dtype=float))
    radius = np.atleast_1d(np.asarray(turn_radii_m, dtype=float))
    z = np.asarray(sinkage_m, dtype=float)
    load = params.wheel_load_n
    length = contact_length_m(params, z)
    area = length * params["vehicle.tire_width_m"]
    c, phi, gamma = params.cohesion_pa, params.friction_angle_rad, params.unit_weight_n_per_m3
    capacity = physics.lateral_shear_capacity_n(load, area, c, phi) + (
        physics.lateral_bulldozing_capacity_n(length, z, gamma, c, phi)
    )
    capacity = np.broadcast_to(capacity, radius.shape)
    demand = physics.lateral_force_demand_n(load, v[:, None], radius[None, :])
    displacement = physics.lateral_displacement_m(demand, capacity, params["soil.shear_modulus_m"])
    with np.errstate(invalid="ignore"):
        power = physics.lateral_power_w(demand, displacement, v[:, None], length)
    return LateralSweep(
        speed_m_s=v,
        turn_radius_m=radius,
        sinkage_m=z,
        demand_n=demand,
        capacity_n=capacity,
        displacement_m=displacement,
        power_w=np.where(np.isfinite(displacement), power, np.inf),
        max_speed_m_s=physics.max_turning_speed_m_s(radius, capacity, load),
    )


def lateral_sinkage_sweep(
    params: TerrainParams,
    speed_m_s: float,
    turn_radius_m: float,
    sinkages_m: ArrayLike,
) -> LateralSweep:
    """
    One turning tire at a fixed speed and radius over a range of sinkages (Fig. 11).

    Parameters
    ----------
    params : TerrainParams
        Tire load and size, soil strength.
    speed_m_s : float
        Travel speed [m/s].
    turn_radius_m : float
        Turning radius [m].
    sinkages_m : array_like
        Sinkages (rut depths) [m].

    Returns
    -------
    LateralSweep
        With one speed and one "radius" entry per sinkage.
    """
    z = np.asarray(sinkages_m, dtype=float)
    return lateral_sweep(params, [speed_m_s], np.full(z.shape, float(turn_radius_m)), z)


# --- longitudinal bulldozing (Figs. 13-14) -----------------------------------------------
def longitudinal_bulldozing_power_w(
    params: TerrainParams,
    rut_depths_m: ArrayLike,
    speed_m_s: ArrayLike,
    *,
    friction_angle_deg: float | None = None,
) -> NDArray[np.float64]:
    """
    Power one tire spends pushing the soil wedge ahead of it (paper 4.3), ``F v``.

    Parameters
    ----------
    params : TerrainParams
        Tire radius and width, soil unit weight and strength.
    rut_depths_m : array_like
        Tire sinkage (rut depth) [m].
    speed_m_s : array_like
        Travel speed, broadcast against ``rut_depths_m`` [m/s].
    friction_angle_deg : float, optional
        Friction angle replacing the soil's, cohesion unchanged (Fig. 14) [deg].

    Returns
    -------
    numpy.ndarray
        Power [W].
    """
    phi = params.friction_angle_rad if friction_angle_deg is None else math.radians(
        friction_angle_deg
    )
    wedge = physics.longitudinal_wedge_height(rut_depths_m, params.tire_radius_m, phi)
    force = physics.passive_bulldozing_force(
        params["vehicle.tire_width_m"], wedge, params.unit_weight_n_per_m3, params.cohesion_pa,
        phi,
    )
    return force * np.asarray(speed_m_s, dtype=float)


def longitudinal_onset_m(
    params: TerrainParams, *, friction_angle_deg: float | None = None
) -> float:
    """
    Rut depth below which a tire bulldozes no soil ahead of it (paper 4.3, about 11.5 cm).

    Parameters
    ----------
    params : TerrainParams
        Tire radius, soil friction angle.
    friction_angle_deg : float, optional
        Friction angle replacing the soil's [deg].

    Returns
    -------
    float
        Onset depth [m].
    """
    phi = params.friction_angle_rad if friction_angle_deg is None else math.radians(
        friction_angle_deg
    )
    probe = params.tire_radius_m
    # Past the onset the wedge grows one-for-one with the rut depth.
    return float(probe - physics.longitudinal_wedge_height(probe, params.tire_radius_m, phi))


# --- the incumbent semi-empirical model --------------------------------------------------
def motion_resistance_comparison(params: TerrainParams) -> dict[str, float]:
    """
    Motion resistance coefficient of one tire: WES/Brixius equations and the grid model.

    The semi-empirical numbers use the soil's rating cone index. The grid model
    drives the vehicle straight on fresh soil, free rolling, and its motion
    resistance per wheel is the compaction plus longitudinal bulldozing power
    over the speed, averaged over the end of the run.

    Parameters
    ----------
    params : TerrainParams
        Vehicle, tire and soil parameters.

    Returns
    -------
    dict
        ``wes_mobility_number``, ``wismer_luth_wheel_numeric``,
        ``wismer_luth_resistance_ratio``, ``brixius_mobility_number``,
        ``brixius_resistance_ratio``, ``model_front_resistance_ratio`` (first axle,
        fresh soil), ``model_mean_resistance_ratio`` (all wheels), all [-].
    """
    cone_index_pa = params["soil.rci_kpa"] * 1e3
    tire = (
        params["vehicle.tire_width_m"], params["vehicle.tire_diameter_m"], params.wheel_load_n,
        params["vehicle.tire_deflection_m"], params["vehicle.tire_section_height_m"],
    )
    wes = float(semi_empirical.wes_clay_mobility_number(cone_index_pa, *tire))
    wheel_numeric = float(semi_empirical.wismer_luth_wheel_numeric(cone_index_pa, *tire[:3]))
    brixius = float(semi_empirical.brixius_mobility_number(cone_index_pa, *tire))

    model = TerrainModel(params)
    v = RESISTANCE_SPEED_M_S
    dt = RESISTANCE_DT_S
    n_steps = int(round(RESISTANCE_DURATION_S / dt))
    n_average = int(round(RESISTANCE_AVERAGE_S / dt))
    # Free rolling: the tire's rolling radius is its centre height over the flat patch.
    spin = np.full(len(params.wheel_names), v / model.rolling_radius_m)
    resisted_power = np.zeros(len(params.wheel_names))
    for k in range(n_steps):
        wheels = wheel_states_from_vehicle(
            params, x_m=v * k * dt, y_m=0.0, yaw_rad=0.0, vx_m_s=v, vy_m_s=0.0,
            yaw_rate_rad_s=0.0, spin_rad_s=spin,
        )
        result = model.step(dt, wheels)
        if k >= n_steps - n_average:
            resisted_power += result.power_compaction_w + result.power_longitudinal_bulldozing_w
    ratio = resisted_power / n_average / v / params.wheel_load_n
    x = np.asarray(params["vehicle.wheel_x_m"], dtype=float)
    return {
        "wes_mobility_number": wes,
        "wismer_luth_wheel_numeric": wheel_numeric,
        "wismer_luth_resistance_ratio": float(semi_empirical.wismer_luth_motion_resistance_ratio(wheel_numeric)),
        "brixius_mobility_number": brixius,
        "brixius_resistance_ratio": float(semi_empirical.brixius_motion_resistance_ratio(brixius)),
        "model_front_resistance_ratio": float(np.mean(ratio[x == x.max()])),
        "model_mean_resistance_ratio": float(np.mean(ratio)),
    }


# --- all scenarios and the table ---------------------------------------------------------
@dataclass(frozen=True)
class TableRow:
    """
    One number the paper reports, beside the model's.

    Attributes
    ----------
    key : str
        Stable identifier (CSV ``key`` column).
    quantity : str
        What is compared, with the reading used.
    unit : str
        Unit of the values.
    paper : str
        What the paper reports, as text.
    paper_value : float or None
        The paper's number, where it gives one.
    model_value : float
        The model's number.
    agreement : str
        Agreement, and why where it differs.
    """

    key: str
    quantity: str
    unit: str
    paper: str
    paper_value: float | None
    model_value: float
    agreement: str


@dataclass(frozen=True)
class PaperResults:
    """
    Everything :func:`run_paper` computes: scenario results and the comparison table.

    Attributes
    ----------
    params : TerrainParams
        Parameters used.
    speed_histories : dict
        Element history per speed [m/s] (Figs. 5-7).
    saturation_histories : dict
        Element history per degree of saturation [%] at 1.5 m/s (Fig. 8).
    lateral : LateralSweep
        Figs. 9, 10 and 12.
    sinkage : LateralSweep
        Fig. 11.
    longitudinal_power_w : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per speed [m/s] (Fig. 13) [W].
    friction_power_w : dict
        Bulldozing power over ``RUT_DEPTHS_M`` per friction angle [deg] (Fig. 14) [W].
    resistance : dict
        :func:`motion_resistance_comparison`.
    rows : list of TableRow
        The comparison table.
    """

    params: TerrainParams
    speed_histories: dict[float, ElementHistory]
    saturation_histories: dict[float, ElementHistory]
    lateral: LateralSweep
    sinkage: LateralSweep
    longitudinal_power_w: dict[float, NDArray]
    friction_power_w: dict[float, NDArray]
    resistance: dict[str, float]
    rows: list[TableRow]


def _verdict(model: float, paper: float, tolerance: float) -> str:
    if abs(model - paper) <= tolerance:
        return "agrees"
    return f"differs by {model - paper:+.1f}"


def _at(grid: NDArray, values: NDArray, where: float) -> float:
    return float(values[int(np.argmin(np.abs(grid - where)))])


def _element_rows(
    stats: PassStatistics,
    final_rho: dict[float, float],
    final_rho_sat: dict[float, float],
    rho0: float,
    loading: ElementLoading,
    loading_tau_s: float,
) -> list[TableRow]:
    drho = {v: r - rho0 for v, r in final_rho.items()}
    drho_sat = {s: r - rho0 for s, r in final_rho_sat.items()}
    v0, v1, v2 = SPEEDS_M_S
    s0, s1, s2 = SATURATIONS_PCT
    a = float(stats.density_rise_relative_pct)
    b = float(stats.density_change_growth_pct)
    c = float(stats.density_change_mean_pct)
    p = float(stats.peak_power_drop_pct)
    sp = {v: float(_relative_pct(final_rho[v], final_rho[v0])) for v in (v1, v2)}
    spd = {v: float(_relative_pct(drho[v], drho[v0])) for v in (v1, v2)}
    sat = {s: float(_relative_pct(final_rho_sat[s], final_rho_sat[s0])) for s in (s1, s2)}
    satd = {s: float(_relative_pct(drho_sat[s], drho_sat[s0])) for s in (s1, s2)}
    final_needed = rho0 * 1.14**4 / 1e3
    pressure_kpa = loading.pressure_pa / 1e3
    dwell_s = [loading.contact_length_m / v for v in (v2, v0)]
    return [
        TableRow("density_rise_relative_pct",
                 "Density rise per pass, relative to the density before the pass "
                 "(mean of 4 passes, 3 m/s)", "%", "14 % per pass", 14.0, a,
                 f"{_verdict(a, 14.0, 1.0)}: 14 % on each of 4 passes would need a final density "
                 f"of {final_needed:.2f} g/cm^3, not plausible 5 cm below a "
                 f"{pressure_kpa:.0f} kPa tire"),
        TableRow("density_change_growth_pct",
                 "Growth of the accumulated density change from pass to pass "
                 "(mean of passes 2-4, 3 m/s; calibration target)", "%", "14 % per pass", 14.0,
                 b, f"{_verdict(b, 14.0, 2.0)}: 14 % and -27 % can be met together only with "
                 "little total compaction, which weakens the speed effect; the calibration "
                 "balances the two"),
        TableRow("density_change_mean_pct",
                 "Accumulated density change relative to the undisturbed density, "
                 "mean over the 4 passes (3 m/s)", "%", "14 % per pass", 14.0, c,
                 f"{_verdict(c, 14.0, 2.0)}: a third reading, not a calibration target"),
        TableRow("peak_power_drop_pct",
                 "Change of the peak compaction power from pass to pass "
                 "(mean of passes 2-4, 3 m/s)", "%", "-27 % per pass", -27.0, p,
                 f"{_verdict(p, -27.0, 3.0)}: peak power follows the gap to the virgin curve, "
                 "which each pass closes by a fraction set by dwell time / tau"),
        TableRow("final_density_change_3_pct",
                 "Final density at 3 m/s relative to 1.5 m/s", "%", "-2.9 %", -2.9, sp[v1],
                 f"{_verdict(sp[v1], -2.9, 0.5)}: shorter dwell under each tire, less relaxation "
                 "toward the virgin curve; the effect grows with the total compaction"),
        TableRow("final_density_change_6_pct",
                 "Final density at 6 m/s relative to 1.5 m/s", "%", "-4.8 %", -4.8, sp[v2],
                 f"{_verdict(sp[v2], -4.8, 0.5)}"),
        TableRow("final_density_increase_change_3_pct",
                 "Final density increase (rho - rho_0) at 3 m/s relative to 1.5 m/s", "%",
                 "-2.9 %", -2.9, spd[v1],
                 f"{_verdict(spd[v1], -2.9, 0.5)}: with tau = {loading_tau_s:g} s and dwell "
                 f"times of {dwell_s[0]:.2f}-{dwell_s[1]:.2f} s the increase itself is "
                 "speed-sensitive; the paper's numbers fit the final density reading"),
        TableRow("final_density_increase_change_6_pct",
                 "Final density increase at 6 m/s relative to 1.5 m/s", "%", "-4.8 %", -4.8,
                 spd[v2], f"{_verdict(spd[v2], -4.8, 0.5)}"),
        TableRow("final_density_change_s50_pct",
                 "Final density at S = 50 % relative to S = 30 % (1.5 m/s)", "%", "+3.6 %", 3.6,
                 sat[s1], f"{_verdict(sat[s1], 3.6, 0.5)}: S_T shifts the virgin curve "
                 "(Eq. 3); the element follows it"),
        TableRow("final_density_change_s70_pct",
                 "Final density at S = 70 % relative to S = 30 % (1.5 m/s)", "%", "+7.4 %", 7.4,
                 sat[s2], f"{_verdict(sat[s2], 7.4, 0.5)}: Eq. 3 is linear in S, so the two "
                 "steps are nearly equal, as the paper's 3.6 / 7.4 are"),
        TableRow("final_density_increase_change_s50_pct",
                 "Final density increase at S = 50 % relative to S = 30 %", "%", "+3.6 %", 3.6,
                 satd[s1], f"{_verdict(satd[s1], 3.6, 0.5)}: the increase reading; the "
                 "curve's shift S_T dS is a large part of a small increase"),
        TableRow("final_density_increase_change_s70_pct",
                 "Final density increase at S = 70 % relative to S = 30 %", "%", "+7.4 %", 7.4,
                 satd[s2], f"{_verdict(satd[s2], 7.4, 0.5)}: the increase reading"),
        TableRow("final_density_1p5_g_cm3", "Final density at 1.5 m/s, S = 50 % (plausibility)",
                 "g/cm^3", "not reported", None, final_rho[v0] / 1e3,
                 f"below {PLAUSIBLE_DENSITY_G_CM3} g/cm^3: plausible for a compacted CL soil"
                 if final_rho[v0] / 1e3 < PLAUSIBLE_DENSITY_G_CM3
                 else f"above {PLAUSIBLE_DENSITY_G_CM3} g/cm^3: not plausible"),
    ]


def _lateral_rows(lateral: LateralSweep, sinkage: LateralSweep,
                  params: TerrainParams) -> list[TableRow]:
    radius = lateral.turn_radius_m
    power = lateral.power_w
    j = lateral.displacement_m
    ok = np.all(np.isfinite(power), axis=0)
    orders_low = np.log10(power[1, ok] / power[0, ok])
    orders_high = np.log10(power[2, ok] / power[1, ok])
    r_min_ok = float(radius[ok].min())
    i3 = SPEEDS_M_S.index(3.0)
    j_ratio_low = _at(radius, j[i3], 10.0) / _at(radius, j[i3], 25.0)
    j_ratio_high = _at(radius, j[i3], 25.0) / _at(radius, j[i3], 100.0)
    p_ratio_low = _at(radius, power[i3], 10.0) / _at(radius, power[i3], 25.0)
    both_slid = np.isinf(j[1:]) & np.isinf(j[:-1])
    speed_monotone = bool(np.all((j[1:] > j[:-1]) | both_slid))
    radius_monotone = bool(np.all(np.diff(j[:, ok], axis=1) < 0))
    vmax = lateral.max_speed_m_s
    vmax_monotone = bool(np.all(np.diff(vmax) > 0))
    vmax_100 = _at(radius, vmax, 100.0)
    top_speed = params["vehicle.max_speed_m_s"]
    j_sink = sinkage.displacement_m[0]
    return [
        TableRow("lateral_power_orders_1p5_to_3",
                 f"Lateral power 3 m/s over 1.5 m/s, z = {LATERAL_SINKAGE_M} m, R = 30 m",
                 "orders of magnitude", "1.5", 1.5,
                 float(np.log10(_at(radius, power[1], 30.0) / _at(radius, power[0], 30.0))),
                 f"agrees: P = F j v / l with F ~ v^2 and j ~ F at low load, so P ~ v^5 and "
                 f"doubling v gives 2^5 = 10^1.5; {orders_low.min():.2f}-{orders_low.max():.2f} "
                 f"over R = {r_min_ok:.1f}-100 m"),
        TableRow("lateral_power_orders_3_to_6",
                 f"Lateral power 6 m/s over 3 m/s, z = {LATERAL_SINKAGE_M} m, R = 30 m",
                 "orders of magnitude", "1.5", 1.5,
                 float(np.log10(_at(radius, power[2], 30.0) / _at(radius, power[1], 30.0))),
                 f"agrees at large R; {orders_high.min():.2f}-{orders_high.max():.2f} over "
                 f"R = {r_min_ok:.1f}-100 m, more near slide-out where j grows faster than F"),
        TableRow("lateral_displacement_ratio_10_25",
                 "Lateral displacement j(R = 10 m) / j(R = 25 m), 3 m/s", "-",
                 "increases substantially below R = 25 m", None, j_ratio_low,
                 f"same trend: j ~ 1/R at low load (j(25)/j(100) = {j_ratio_high:.1f}), steeper "
                 "toward slide-out; on a linear axis the knee sits near 25 m"),
        TableRow("lateral_power_ratio_10_25",
                 "Lateral power P(R = 10 m) / P(R = 25 m), 3 m/s", "-",
                 "increases substantially below R = 25 m", None, p_ratio_low,
                 "same trend: P ~ 1/R^2 at low load"),
        TableRow("lateral_trends_monotone",
                 "Displacement and power increase with speed and decrease with radius "
                 "(1 = true)", "-", "yes", 1.0, float(speed_monotone and radius_monotone),
                 "agrees" if speed_monotone and radius_monotone else "differs"),
        TableRow("max_speed_r5_m_s", "Slide-out speed at R = 5 m, z = 0.05 m", "m/s",
                 "increases with radius", None, _at(radius, vmax, 5.0),
                 "v_max = sqrt(g R F_max / W): grows as sqrt(R)"),
        TableRow("max_speed_r25_m_s", "Slide-out speed at R = 25 m", "m/s",
                 "increases with radius", None, _at(radius, vmax, 25.0),
                 "agrees" if vmax_monotone else "differs"),
        TableRow("max_speed_r100_m_s", "Slide-out speed at R = 100 m", "m/s",
                 "increases with radius", None, vmax_100,
                 f"{'above' if vmax_100 > top_speed else 'below'} the vehicle's top speed of "
                 f"{top_speed:g} m/s (the grid model caps its reported limit there)"),
        TableRow("lateral_displacement_z0p05_mm",
                 f"Lateral displacement at z = 0.05 m, {SINKAGE_SWEEP_SPEED_M_S:g} m/s, "
                 f"R = {SINKAGE_SWEEP_RADIUS_M:g} m (Fig. 11)", "mm",
                 "curve only", None, 1e3 * _at(sinkage.sinkage_m, j_sink, 0.05),
                 f"{1e3 * _at(sinkage.sinkage_m, j_sink, 0.30):.1f} mm at 0.30 m: the wall "
                 "and the longer patch raise the capacity, so j falls with sinkage"),
    ]


def _longitudinal_rows(params: TerrainParams, longitudinal: dict[float, NDArray],
                       friction: dict[float, NDArray]) -> list[TableRow]:
    onset_cm = 100.0 * longitudinal_onset_m(params)
    depth = RUT_DEPTHS_M
    v0, v1, v2 = SPEEDS_M_S
    p = {v: _at(depth, longitudinal[v], READ_DEPTH_M) for v in SPEEDS_M_S}
    below = depth < onset_cm / 100.0
    zero_below = bool(np.all(np.concatenate([longitudinal[v][below] for v in SPEEDS_M_S]) == 0))
    rising = bool(all(np.all(np.diff(longitudinal[v][~below]) > 0) for v in SPEEDS_M_S))
    phis = sorted(friction)
    p_phi = [_at(depth, friction[phi], READ_DEPTH_M) for phi in phis]
    phi_monotone = bool(np.all(np.diff(p_phi) > 0))
    phi_text = " / ".join(f"{x / 1e3:.1f}" for x in p_phi)
    radius = params.tire_radius_m
    need_radius = 0.115 / (onset_cm / 100.0) * radius
    return [
        TableRow("longitudinal_onset_cm", "Rut depth at which longitudinal bulldozing starts",
                 "cm", "approximately 11.5 cm", 11.5, onset_cm,
                 f"R (1 - cos(45 deg - phi/2)) = {onset_cm:.2f} cm with R = {radius:.3f} m, "
                 f"phi = {params['soil.friction_angle_deg']:g} deg; 11.5 cm would need "
                 f"R = {need_radius:.3f} m or phi = 15.1 deg, or is read off a coarse depth grid"),
        TableRow("longitudinal_zero_then_rising",
                 "Power zero below the onset, then rising with rut depth (1 = true)", "-", "yes",
                 1.0, float(zero_below and rising),
                 "agrees" if zero_below and rising else "differs"),
        TableRow("longitudinal_6_vs_3_rel6_pct",
                 f"(P(6) - P(3)) / P(6), z = {READ_DEPTH_M} m", "%", "50 % greater", 50.0,
                 100.0 * (p[v2] - p[v1]) / p[v2],
                 "agrees when the difference is taken relative to the 6 m/s value: P = F v "
                 "with F independent of v"),
        TableRow("longitudinal_6_vs_3_rel3_pct",
                 f"(P(6) - P(3)) / P(3), z = {READ_DEPTH_M} m", "%", "50 % greater", 50.0,
                 100.0 * (p[v2] - p[v1]) / p[v1],
                 "the other convention: doubling v doubles P"),
        TableRow("longitudinal_6_vs_1p5_rel6_pct",
                 f"(P(6) - P(1.5)) / P(6), z = {READ_DEPTH_M} m", "%", "76 % greater", 76.0,
                 100.0 * (p[v2] - p[v0]) / p[v2],
                 "agrees within rounding relative to the 6 m/s value (exactly 75 %)"),
        TableRow("longitudinal_6_vs_1p5_rel1p5_pct",
                 f"(P(6) - P(1.5)) / P(1.5), z = {READ_DEPTH_M} m", "%", "76 % greater", 76.0,
                 100.0 * (p[v2] - p[v0]) / p[v0], "the other convention: P(6) = 4 P(1.5)"),
        TableRow("longitudinal_power_phi_increasing",
                 f"Power increases with phi = {', '.join(f'{x:g}' for x in phis)} deg "
                 f"(c = {params['soil.cohesion_kpa']:g} kPa, {SENSITIVITY_SPEED_M_S} m/s, "
                 f"z = {READ_DEPTH_M} m; 1 = true)", "-", "yes", 1.0, float(phi_monotone),
                 f"{'agrees' if phi_monotone else 'differs'}: {phi_text} kW; a larger phi "
                 "lowers the onset (bigger wedge) and raises N_phi"),
    ]


def _resistance_rows(resistance: Mapping[str, float]) -> list[TableRow]:
    return [
        TableRow("vti_wismer_luth_resistance_ratio",
                 "Motion resistance / load, Wismer-Luth 1.2/C_n + 0.04 (C_n = RCI b d / W)", "-",
                 "not reported (the incumbent VTI)", None,
                 resistance["wismer_luth_resistance_ratio"],
                 f"C_n = {resistance['wismer_luth_wheel_numeric']:.2f} (WES clay mobility "
                 f"number N_c = {resistance['wes_mobility_number']:.2f})"),
        TableRow("vti_brixius_resistance_ratio", "Motion resistance / load, Brixius (slip 0)", "-",
                 "not reported (the incumbent VTI)", None,
                 resistance["brixius_resistance_ratio"],
                 f"B_n = {resistance['brixius_mobility_number']:.2f}"),
        TableRow("model_front_resistance_ratio",
                 "Motion resistance / load, grid model, first axle on fresh soil, 3 m/s", "-",
                 "physics model, not reported", None, resistance["model_front_resistance_ratio"],
                 "compaction + longitudinal bulldozing power / (v W)"),
        TableRow("model_mean_resistance_ratio",
                 "Motion resistance / load, grid model, mean of all wheels", "-",
                 "physics model, not reported", None, resistance["model_mean_resistance_ratio"],
                 "rear axles roll in the ruts of the front ones"),
    ]


def run_paper(
    params: TerrainParams | None = None,
    *,
    progress: Callable[[str], None] = lambda _msg: None,
) -> PaperResults:
    """
    Run every scenario of the paper's Section 4 and build the comparison table.

    Parameters
    ----------
    params : TerrainParams, optional
        Defaults to the schema defaults (Stryker on CL soil).
    progress : callable, optional
        Called with a one-line message as each scenario finishes.

    Returns
    -------
    PaperResults
    """
    params = TerrainParams.from_mapping() if params is None else params
    speed_histories = {v: element_history(params, v) for v in SPEEDS_M_S}
    progress("single element at 1.5, 3 and 6 m/s (Figs. 5-7)")
    saturation_histories = {
        s: element_history(params.replace({"soil.saturation_pct": s}), SATURATION_SPEED_M_S)
        for s in SATURATIONS_PCT
    }
    progress("single element at S = 30, 50, 70 % (Fig. 8)")
    lateral = lateral_sweep(params, SPEEDS_M_S, TURN_RADII_M, LATERAL_SINKAGE_M)
    sinkage = lateral_sinkage_sweep(params, SINKAGE_SWEEP_SPEED_M_S, SINKAGE_SWEEP_RADIUS_M,
                                    RUT_DEPTHS_M)
    progress("lateral bulldozing (Figs. 9-12)")
    longitudinal = {v: longitudinal_bulldozing_power_w(params, RUT_DEPTHS_M, v)
                    for v in SPEEDS_M_S}
    friction = {phi: longitudinal_bulldozing_power_w(params, RUT_DEPTHS_M, SENSITIVITY_SPEED_M_S,
                                                     friction_angle_deg=phi)
                for phi in FRICTION_ANGLES_DEG}
    progress("longitudinal bulldozing (Figs. 13-14)")
    resistance = motion_resistance_comparison(params)
    progress("motion resistance: semi-empirical VTI and the grid model")

    stats = pass_statistics(speed_histories[ELEMENT_SPEED_M_S].passes)
    rows = (
        _element_rows(
            stats,
            {v: float(h.final_density_kg_m3) for v, h in speed_histories.items()},
            {s: float(h.final_density_kg_m3) for s, h in saturation_histories.items()},
            params.bulk_density_kg_m3,
            speed_histories[ELEMENT_SPEED_M_S].loading,
            params["soil.time_constant_s"],
        )
        + _lateral_rows(lateral, sinkage, params)
        + _longitudinal_rows(params, longitudinal, friction)
        + _resistance_rows(resistance)
    )
    return PaperResults(params, speed_histories, saturation_histories, lateral, sinkage,
                        longitudinal, friction, resistance, rows)


def markdown_table(rows: Sequence[TableRow]) -> str:
    """
    The comparison table as markdown: quantity, paper, model, agreement.

    Parameters
    ----------
    rows : sequence of TableRow

    Returns
    -------
    str
    """
    lines = ["| quantity | paper | model | agreement / why |", "|---|---|---|---|"]
    for row in rows:
        unit = "" if row.unit in ("-", "") else f" {row.unit}"
        lines.append(f"| {row.quantity} | {row.paper} | {row.model_value:.4g}{unit} | "
                     f"{row.agreement} |")
    return "\n".join(lines) + "\n"


# --- calibration -------------------------------------------------------------------------
@dataclass(frozen=True)
class CalibrationCandidate:
    """
    One parameter set of the calibration search and its single-element results.

    Attributes
    ----------
    tire_deflection_m : float
        ``vehicle.tire_deflection_m`` [m].
    compression_index_g_cm3 : float
        ``soil.compression_index_g_cm3`` [g/cm^3].
    preconsolidation_stress_kpa : float
        ``soil.preconsolidation_stress_kpa`` [kPa].
    saturation_slope_g_cm3 : float
        ``soil.saturation_slope_g_cm3`` [g/cm^3].
    score : float
        Sum of squared relative misses of :data:`CALIBRATION_TARGETS_PCT`; ``inf``
        where a final density exceeds the plausible limit [-].
    metrics_pct : dict
        The model's value of each target, plus ``density_rise_relative_pct`` [%].
    max_final_density_g_cm3 : float
        Largest final density of the speed and saturation runs [g/cm^3].
    largest_rise_ratio : float
        Largest ratio of a pass's density rise to the previous one's, over the
        three speeds [-].
    """

    tire_deflection_m: float
    compression_index_g_cm3: float
    preconsolidation_stress_kpa: float
    saturation_slope_g_cm3: float
    score: float
    metrics_pct: dict[str, float]
    max_final_density_g_cm3: float
    largest_rise_ratio: float

    def as_params(self) -> dict[str, float]:
        """The candidate as schema parameter values."""
        return {
            "vehicle.tire_deflection_m": self.tire_deflection_m,
            "soil.compression_index_g_cm3": self.compression_index_g_cm3,
            "soil.preconsolidation_stress_kpa": self.preconsolidation_stress_kpa,
            "soil.saturation_slope_g_cm3": self.saturation_slope_g_cm3,
        }


def calibrate(
    params: TerrainParams | None = None,
    *,
    deflections_m: Sequence[float] = (0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.10, 0.12),
    compression_indices_g_cm3: Sequence[float] = (0.10, 0.125, 0.15, 0.20, 0.25, 0.30, 0.35,
                                                  0.40),
    preconsolidation_stresses_kpa: Sequence[float] = (5.0, 10.0, 15.0, 20.0, 25.0, 35.0, 50.0,
                                                      75.0, 100.0),
    saturation_slopes_g_cm3: Sequence[float] = tuple(np.round(np.arange(0.05, 0.505, 0.01), 2)),
    targets_pct: Mapping[str, float] = CALIBRATION_TARGETS_PCT,
    max_density_g_cm3: float = PLAUSIBLE_DENSITY_G_CM3,
    rise_ratio_limit: float = RISE_RATIO_LIMIT,
) -> list[CalibrationCandidate]:
    """
    Coarse grid search of the four free parameters against the paper's Section 4.1 numbers.

    The free parameters (not in the paper) are the tire deflection, which sets
    the contact length and pressure, and the compression index, preconsolidation
    stress and saturation slope of Eq. 3. For each deflection the element is
    integrated once per speed and saturation with the law's constants as arrays
    over the other three. The score is the sum over the targets of
    ``(model / paper - 1)^2``. Candidates score ``inf`` where the largest final
    density exceeds ``max_density_g_cm3``, or where at some speed the density
    rise of a pass is more than ``rise_ratio_limit`` times the previous one's
    (the paper's trend of a rise decreasing pass by pass).

    Parameters
    ----------
    params : TerrainParams, optional
        Everything else; defaults to the schema defaults.
    deflections_m, compression_indices_g_cm3, preconsolidation_stresses_kpa,
    saturation_slopes_g_cm3 : sequence of float
        Grid values [m], [g/cm^3], [kPa], [g/cm^3].
    targets_pct : Mapping, default CALIBRATION_TARGETS_PCT
        Paper values of the targets [%].
    max_density_g_cm3 : float, default 1.9
        Plausibility limit of the final density [g/cm^3].
    rise_ratio_limit : float, default 0.95
        Largest accepted ratio of a pass's density rise to the previous one's [-].

    Returns
    -------
    list of CalibrationCandidate
        Every grid point, best (lowest score) first.
    """
    params = TerrainParams.from_mapping() if params is None else params
    c_grid = np.asarray(compression_indices_g_cm3, dtype=float)[:, None, None]
    sk_grid = np.asarray(preconsolidation_stresses_kpa, dtype=float)[None, :, None]
    st_grid = np.asarray(saturation_slopes_g_cm3, dtype=float)[None, None, :]
    shape = np.broadcast_shapes(c_grid.shape, sk_grid.shape, st_grid.shape)
    v0, v1, v2 = SPEEDS_M_S
    s0, s1, s2 = SATURATIONS_PCT
    candidates: list[CalibrationCandidate] = []

    def run(p: TerrainParams, speed: float) -> ElementPasses:
        law = dataclasses.replace(
            compaction_law(p),
            compression_index_kg_m3=c_grid * 1e3,
            reference_stress_pa=sk_grid * 1e3,
            saturation_slope_kg_m3=st_grid * 1e3,
        )
        return element_passes(p, speed, law=law)

    for deflection in deflections_m:
        base = params.replace({"vehicle.tire_deflection_m": float(deflection)})
        by_speed = {v: run(base, v) for v in SPEEDS_M_S}
        by_saturation = {s: run(base.replace({"soil.saturation_pct": s}), SATURATION_SPEED_M_S)
                         for s in (s0, s2)}
        if SATURATION_SPEED_M_S in by_speed and base["soil.saturation_pct"] == s1:
            by_saturation[s1] = by_speed[SATURATION_SPEED_M_S]
        else:
            by_saturation[s1] = run(base.replace({"soil.saturation_pct": s1}),
                                    SATURATION_SPEED_M_S)
        stats = pass_statistics(by_speed[ELEMENT_SPEED_M_S])
        final = {v: h.final_density_kg_m3 for v, h in by_speed.items()}
        final_sat = {s: h.final_density_kg_m3 for s, h in by_saturation.items()}
        metrics = {
            "density_change_growth_pct": stats.density_change_growth_pct,
            "peak_power_drop_pct": stats.peak_power_drop_pct,
            "final_density_change_3_pct": _relative_pct(final[v1], final[v0]),
            "final_density_change_6_pct": _relative_pct(final[v2], final[v0]),
            "final_density_change_s50_pct": _relative_pct(final_sat[s1], final_sat[s0]),
            "final_density_change_s70_pct": _relative_pct(final_sat[s2], final_sat[s0]),
            "density_rise_relative_pct": stats.density_rise_relative_pct,
        }
        metrics = {k: np.broadcast_to(m, shape) for k, m in metrics.items()}
        score = sum((metrics[k] / target - 1.0) ** 2 for k, target in targets_pct.items())
        max_final = np.max([np.broadcast_to(f, shape) for f in (*final.values(),
                                                                 *final_sat.values())], axis=0)
        rise_ratio = np.max([np.broadcast_to(pass_statistics(h).largest_rise_ratio, shape)
                             for h in by_speed.values()], axis=0)
        feasible = (max_final / 1e3 <= max_density_g_cm3) & (rise_ratio <= rise_ratio_limit)
        score = np.where(feasible, score, np.inf)
        for idx in np.ndindex(shape):
            candidates.append(CalibrationCandidate(
                tire_deflection_m=float(deflection),
                compression_index_g_cm3=float(c_grid[idx[0], 0, 0]),
                preconsolidation_stress_kpa=float(sk_grid[0, idx[1], 0]),
                saturation_slope_g_cm3=float(st_grid[0, 0, idx[2]]),
                score=float(score[idx]),
                metrics_pct={k: float(m[idx]) for k, m in metrics.items()},
                max_final_density_g_cm3=float(max_final[idx]) / 1e3,
                largest_rise_ratio=float(rise_ratio[idx]),
            ))
    candidates.sort(key=lambda cand: cand.score)
    return candidates


# --- output ------------------------------------------------------------------------------
def _write_csv(path: Path, rows: Sequence[TableRow]) -> None:
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["key", "quantity", "unit", "paper", "paper_value", "model_value",
                         "agreement"])
        for row in rows:
            writer.writerow([row.key, row.quantity, row.unit, row.paper,
                             "" if row.paper_value is None else f"{row.paper_value:g}",
                             f"{row.model_value:.6g}", row.agreement])


def _figures(results: PaperResults) -> dict[str, Callable[[Path], Path]]:
    """One drawing function per figure file."""
    from terrain_soil.report import plots

    p = results.params
    h3 = results.speed_histories[ELEMENT_SPEED_M_S]
    lat = results.lateral
    depth_cm = 100.0 * RUT_DEPTHS_M

    def density_curves(histories: Mapping[float, ElementHistory], fmt: str):
        return [(fmt.format(k), h.loading.time_s, h.density_kg_m3 / 1e3)
                for k, h in histories.items()]

    def speed_label(v: float) -> str:
        return f"{v:g} m/s"

    return {
        "fig05_density.png": lambda path: plots.plot_paper_lines(
            path, [(speed_label(ELEMENT_SPEED_M_S), h3.loading.time_s, h3.density_kg_m3 / 1e3)],
            xlabel="time [s]", ylabel="bulk density [g/cm$^3$]",
            title=f"Fig. 5: element {100 * ELEMENT_DEPTH_M:g} cm deep under the four tires of "
                  f"one side, {ELEMENT_SPEED_M_S:g} m/s",
            event_x=h3.loading.arrival_s, event_label="tire above the element"),
        "fig06_power.png": lambda path: plots.plot_paper_lines(
            path, [(speed_label(ELEMENT_SPEED_M_S), h3.loading.time_s, h3.power_w)],
            xlabel="time [s]", ylabel="power [W]",
            title=f"Fig. 6: power compacting the 1 cm$^3$ element, {ELEMENT_SPEED_M_S:g} m/s",
            event_x=h3.loading.arrival_s, event_label="tire above the element"),
        "fig07_speed.png": lambda path: plots.plot_paper_lines(
            path, density_curves(results.speed_histories, "{:g} m/s"),
            xlabel="time [s]", ylabel="bulk density [g/cm$^3$]",
            title="Fig. 7: element density at three travel speeds"),
        "fig08_saturation.png": lambda path: plots.plot_paper_lines(
            path, density_curves(results.saturation_histories, "S = {:g} %"),
            xlabel="time [s]", ylabel="bulk density [g/cm$^3$]",
            title=f"Fig. 8: element density at three degrees of saturation, "
                  f"{SATURATION_SPEED_M_S:g} m/s"),
        "fig09_lateral_displacement.png": lambda path: plots.plot_paper_lines(
            path, [(speed_label(v), lat.turn_radius_m, 1e3 * lat.displacement_m[k])
                   for k, v in enumerate(lat.speed_m_s)],
            xlabel="turning radius [m]", ylabel="lateral displacement [mm]", log_y=True,
            title=f"Fig. 9: lateral soil displacement of one tire, sinkage {LATERAL_SINKAGE_M} m "
                  "(gaps: slide-out)"),
        "fig10_lateral_power.png": lambda path: plots.plot_paper_lines(
            path, [(speed_label(v), lat.turn_radius_m, lat.power_w[k])
                   for k, v in enumerate(lat.speed_m_s)],
            xlabel="turning radius [m]", ylabel="lateral power [W]", log_y=True,
            title=f"Fig. 10: lateral power of one tire, sinkage {LATERAL_SINKAGE_M} m"),
        "fig11_displacement_vs_sinkage.png": lambda path: plots.plot_paper_lines(
            path, [(f"{SINKAGE_SWEEP_SPEED_M_S:g} m/s, R = {SINKAGE_SWEEP_RADIUS_M:g} m",
                    100.0 * results.sinkage.sinkage_m, 1e3 * results.sinkage.displacement_m[0])],
            xlabel="sinkage (rut depth) [cm]", ylabel="lateral displacement [mm]",
            title="Fig. 11: lateral displacement against sinkage"),
        "fig12_max_speed.png": lambda path: plots.plot_paper_lines(
            path, [(f"sinkage {LATERAL_SINKAGE_M} m", lat.turn_radius_m, lat.max_speed_m_s)],
            xlabel="turning radius [m]", ylabel="maximum speed [m/s]",
            title="Fig. 12: speed at which the tires slide out",
            reference_y=p["vehicle.max_speed_m_s"], reference_label="vehicle top speed"),
        "fig13_longitudinal_bulldozing.png": lambda path: plots.plot_paper_lines(
            path, [(speed_label(v), depth_cm, results.longitudinal_power_w[v] / 1e3)
                   for v in SPEEDS_M_S],
            xlabel="rut depth [cm]", ylabel="power [kW]",
            title="Fig. 13: longitudinal bulldozing power of one tire",
            event_x=[100.0 * longitudinal_onset_m(p)], event_label="onset"),
        "fig14_friction_angle.png": lambda path: plots.plot_paper_lines(
            path, [(f"phi = {phi:g} deg", depth_cm, results.friction_power_w[phi] / 1e3)
                   for phi in sorted(results.friction_power_w)],
            xlabel="rut depth [cm]", ylabel="power [kW]",
            title=f"Fig. 14: longitudinal bulldozing power, c = {p['soil.cohesion_kpa']:g} kPa, "
                  f"{SENSITIVITY_SPEED_M_S:g} m/s"),
        "fig_vti_comparison.png": lambda path: plots.plot_paper_bars(
            path,
            ["Wismer-Luth\n1.2/C_n + 0.04", "Brixius", "grid model\nfirst axle",
             "grid model\nall wheels"],
            [results.resistance["wismer_luth_resistance_ratio"],
             results.resistance["brixius_resistance_ratio"],
             results.resistance["model_front_resistance_ratio"],
             results.resistance["model_mean_resistance_ratio"]],
            ylabel="motion resistance / wheel load [-]",
            title=f"Motion resistance of one tire, RCI {p['soil.rci_kpa']:g} kPa, "
                  f"{RESISTANCE_SPEED_M_S:g} m/s"),
    }


def write_outputs(
    results: PaperResults,
    out_dir: str | Path,
    *,
    progress: Callable[[str], None] = lambda _msg: None,
) -> list[Path]:
    """
    Write the table (markdown and CSV) and every figure into a directory.

    Parameters
    ----------
    results : PaperResults
        From :func:`run_paper`.
    out_dir : str or Path
        Directory, created if missing.
    progress : callable, optional
        Called with a one-line message per file written.

    Returns
    -------
    list of Path
        Files written.

    Raises
    ------
    OSError
        When the directory or a file cannot be written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    table = out / TABLE_FILE
    table.write_text(markdown_table(results.rows))
    written.append(table)
    _write_csv(out / RESULTS_FILE, results.rows)
    written.append(out / RESULTS_FILE)
    progress(f"wrote {TABLE_FILE} and {RESULTS_FILE}")
    for name, draw in _figures(results).items():
        written.append(draw(out / name))
        progress(f"wrote {name}")
    return written


def _write_calibration(path: Path, candidates: Sequence[CalibrationCandidate]) -> None:
    keys = list(candidates[0].metrics_pct) if candidates else []
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["vehicle.tire_deflection_m", "soil.compression_index_g_cm3",
                         "soil.preconsolidation_stress_kpa", "soil.saturation_slope_g_cm3",
                         "score", "max_final_density_g_cm3", "largest_rise_ratio", *keys])
        for cand in candidates:
            writer.writerow([cand.tire_deflection_m, cand.compression_index_g_cm3,
                             cand.preconsolidation_stress_kpa, cand.saturation_slope_g_cm3,
                             f"{cand.score:.6g}", f"{cand.max_final_density_g_cm3:.4f}",
                             f"{cand.largest_rise_ratio:.4f}",
                             *(f"{cand.metrics_pct[k]:.4g}" for k in keys)])


def _describe(cand: CalibrationCandidate) -> str:
    m = cand.metrics_pct
    return (f"deflection {cand.tire_deflection_m:.3f} m, C {cand.compression_index_g_cm3:.2f}, "
            f"sigma_k {cand.preconsolidation_stress_kpa:g} kPa, "
            f"S_T {cand.saturation_slope_g_cm3:.2f} | score {cand.score:.3f} | "
            f"growth {m['density_change_growth_pct']:.1f} %, "
            f"power {m['peak_power_drop_pct']:.1f} %, "
            f"speed {m['final_density_change_3_pct']:.2f} / "
            f"{m['final_density_change_6_pct']:.2f} %, "
            f"S {m['final_density_change_s50_pct']:.2f} / "
            f"{m['final_density_change_s70_pct']:.2f} %, "
            f"max density {cand.max_final_density_g_cm3:.3f} g/cm^3, "
            f"rise ratio {cand.largest_rise_ratio:.2f}")


def main(argv: Sequence[str] | None = None) -> int:
    """
    Console entry point ``terrain-soil-paper OUT_DIR [--params YAML] [--calibrate]``.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name; ``sys.argv[1:]`` when omitted.

    Returns
    -------
    int
        0 on success, 2 on an unusable parameter file or output directory.
    """
    parser = argparse.ArgumentParser(
        prog="terrain-soil-paper",
        description="Reproduce the paper's Section 4 results: table, CSV and figures.",
    )
    parser.add_argument("out_dir", type=Path, help="directory for the table, CSV and PNGs")
    parser.add_argument("--params", type=Path, metavar="YAML",
                        help="ROS parameters file (default: the schema defaults)")
    parser.add_argument("--calibrate", action="store_true",
                        help="search the free parameters against the paper's Fig. 5-8 numbers, "
                             "print the best and write calibration.csv, instead of the figures")
    args = parser.parse_args([str(a) for a in (sys.argv[1:] if argv is None else argv)])
    start = time.perf_counter()

    def progress(message: str) -> None:
        print(f"[{time.perf_counter() - start:5.1f} s] {message}", flush=True)

    try:
        params = (TerrainParams.from_yaml(args.params) if args.params
                  else TerrainParams.from_mapping())
        args.out_dir.mkdir(parents=True, exist_ok=True)
        if args.calibrate:
            candidates = calibrate(params)
            _write_calibration(args.out_dir / CALIBRATION_FILE, candidates)
            for rank, cand in enumerate(candidates[:10], start=1):
                print(f"{rank:2d}. {_describe(cand)}")
            best = candidates[0].as_params()
            print("best: " + ", ".join(f"{k} = {v:g}" for k, v in best.items()))
            progress(f"wrote {CALIBRATION_FILE}")
            return 0
        results = run_paper(params, progress=progress)
        write_outputs(results, args.out_dir, progress=progress)
    except ParamError as err:
        _fail(str(err))
        return 2
    except OSError as err:
        _fail(f"cannot write to {args.out_dir}: {err}")
        return 2
    return 0


def _fail(message: str) -> None:
    # One line on stderr: YAML parser messages span several.
    print("terrain-soil-paper: " + " ".join(message.split()), file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
