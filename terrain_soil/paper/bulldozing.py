"""
Lateral and longitudinal bulldozing of one tire (paper Sections 4.2-4.3, Figs. 9-14).

- the lateral displacement, power and slide-out speed of a turning tire over
  speeds and radii, or over sinkages (Figs. 9-12,
  :mod:`terrain_soil.physics.turning`);
- the longitudinal bulldozing power of one tire over rut depths, speeds and
  friction angles, and the rut depth where it starts (Figs. 13-14,
  :mod:`terrain_soil.physics.bulldozing`).

References
----------
.. [1] The source paper: "A physics-based, deformable soil model for estimating a
   military vehicle's power/energy requirements", Sections 4.2-4.3.

"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from terrain_soil import physics
from terrain_soil.core.params import TerrainParams

__all__ = [
    'LateralSweep',
    'contact_length_m',
    'lateral_sinkage_sweep',
    'lateral_sweep',
    'longitudinal_bulldozing_power_w',
    'longitudinal_onset_m',
]


def contact_length_m(params: TerrainParams, sinkage_m: ArrayLike) -> NDArray[np.float64]:
    """
    Return the contact length of a tire at a sinkage, as the grid model computes it.

    The grid model's contact patch is :func:`terrain_soil.physics.contact_patch`.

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
    length, _ = physics.contact_patch(
        np.atleast_1d(z), params.tire_radius_m, params['vehicle.tire_deflection_m']
    )
    return length.reshape(z.shape)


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
    area = length * params['vehicle.tire_width_m']
    c, phi, gamma = params.cohesion_pa, params.friction_angle_rad, params.unit_weight_n_per_m3
    capacity = physics.lateral_shear_capacity_n(load, area, c, phi) + (
        physics.lateral_bulldozing_capacity_n(length, z, gamma, c, phi)
    )
    capacity = np.broadcast_to(capacity, radius.shape)
    demand = physics.lateral_force_demand_n(load, v[:, None], radius[None, :])
    displacement = physics.lateral_displacement_m(demand, capacity, params['soil.shear_modulus_m'])
    with np.errstate(invalid='ignore'):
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
    phi = (
        params.friction_angle_rad
        if friction_angle_deg is None
        else math.radians(friction_angle_deg)
    )
    wedge = physics.longitudinal_wedge_height(rut_depths_m, params.tire_radius_m, phi)
    force = physics.passive_bulldozing_force(
        params['vehicle.tire_width_m'],
        wedge,
        params.unit_weight_n_per_m3,
        params.cohesion_pa,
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
    phi = (
        params.friction_angle_rad
        if friction_angle_deg is None
        else math.radians(friction_angle_deg)
    )
    probe = params.tire_radius_m
    # Past the onset the wedge grows one-for-one with the rut depth.
    return float(probe - physics.longitudinal_wedge_height(probe, params.tire_radius_m, phi))
