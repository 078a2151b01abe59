"""
Passive-earth-pressure bulldozing of soil by a sunken tire (paper Section 3.2.2, 4.3).

References
----------
.. [1] Terzaghi, K. (1943). Theoretical Soil Mechanics. Wiley, Ch. 2 (passive earth
   pressure, Rankine).
.. [2] Bekker, M. G. (1969). Introduction to Terrain-Vehicle Systems. Univ. Michigan
   Press (bulldozing resistance of wheels).

"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    'flow_value',
    'failure_plane_angle_rad',
    'passive_bulldozing_force',
    'longitudinal_wedge_height',
]


def flow_value(friction_angle_rad: ArrayLike) -> NDArray[np.float64]:
    """
    Flow value of the soil (paper Eq. 6).

    ``N_phi = tan^2(pi/4 + phi/2)``; N_phi(30 deg) = 3.

    Parameters
    ----------
    friction_angle_rad : array_like
        Angle of internal friction phi [rad].

    Returns
    -------
    numpy.ndarray
        N_phi [-].

    References
    ----------
    Paper Eq. (6); [1].

    """
    return np.tan(np.pi / 4.0 + np.asarray(friction_angle_rad, dtype=float) / 2.0) ** 2


def failure_plane_angle_rad(friction_angle_rad: ArrayLike) -> NDArray[np.float64]:
    """
    Inclination of the passive failure plane to the horizontal, ``pi/4 - phi/2``.

    Parameters
    ----------
    friction_angle_rad : array_like
        Angle of internal friction phi [rad].

    Returns
    -------
    numpy.ndarray
        Failure-plane angle [rad].

    References
    ----------
    Paper Section 3.2.2; [1].

    """
    return np.pi / 4.0 - np.asarray(friction_angle_rad, dtype=float) / 2.0


def passive_bulldozing_force(
    width_m: ArrayLike,
    wedge_height_m: ArrayLike,
    unit_weight_n_per_m3: ArrayLike,
    cohesion_pa: ArrayLike,
    friction_angle_rad: ArrayLike,
    *,
    shear_displacement_m: ArrayLike | None = None,
    shear_modulus_m: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """
    Force to shear and displace a passive soil wedge (paper Eq. 5).

    ``F = b (gamma Z^2 N_phi / 2 + 2 c Z sqrt(N_phi))`` at failure; for a known
    displacement j the force is reduced by ``(1 - exp(-j / K))``.

    Parameters
    ----------
    width_m : array_like
        Width b of the pushing face [m].
    wedge_height_m : array_like
        Height Z of the bulldozed wedge, negative values count as 0 [m].
    unit_weight_n_per_m3 : array_like
        Soil unit weight gamma [N/m^3].
    cohesion_pa : array_like
        Cohesion c [Pa].
    friction_angle_rad : array_like
        Angle of internal friction phi [rad].
    shear_displacement_m : array_like, optional
        Displacement j of the wedge; omitted means failure (full force) [m].
    shear_modulus_m : array_like, optional
        Shear deformation modulus K, needed with ``shear_displacement_m`` [m].

    Returns
    -------
    numpy.ndarray
        Bulldozing force [N].

    References
    ----------
    Paper Eqs. (5)-(6); [1], [2].

    """
    z = np.maximum(np.asarray(wedge_height_m, dtype=float), 0.0)
    n_phi = flow_value(friction_angle_rad)
    force = np.asarray(width_m) * (
        0.5 * np.asarray(unit_weight_n_per_m3) * z * z * n_phi
        + 2.0 * np.asarray(cohesion_pa) * z * np.sqrt(n_phi)
    )
    if shear_displacement_m is None:
        return force
    if shear_modulus_m is None:
        raise ValueError('shear_modulus_m is needed with shear_displacement_m')
    j = np.abs(np.asarray(shear_displacement_m, dtype=float))
    return force * -np.expm1(-j / np.asarray(shear_modulus_m, dtype=float))


def longitudinal_wedge_height(
    sinkage_m: ArrayLike,
    tire_radius_m: ArrayLike,
    friction_angle_rad: ArrayLike,
) -> NDArray[np.float64]:
    """
    Height of the soil wedge a sunken tire pushes ahead of itself (paper Section 4.3).

    Only the soil above the failure plane that meets the tire tangentially is
    bulldozed. A plane inclined at ``alpha = pi/4 - phi/2`` touches the tire
    circle where the radius makes alpha with the vertical, at a height
    ``R (1 - cos(alpha))`` above the rut bottom; the wedge is the part of the rut
    depth above that point, ``Z = max(0, z - R (1 - cos(alpha)))``. Soil below
    it passes under the tire and is compacted, not pushed.

    Parameters
    ----------
    sinkage_m : array_like
        Tire sinkage (rut depth) z [m].
    tire_radius_m : array_like
        Tire radius R [m].
    friction_angle_rad : array_like
        Angle of internal friction phi [rad].

    Returns
    -------
    numpy.ndarray
        Wedge height Z, >= 0 [m].

    References
    ----------
    Paper Section 4.3 and Fig. 13 (onset near 11.5 cm for Tables 1-2).

    """
    alpha = failure_plane_angle_rad(friction_angle_rad)
    onset = np.asarray(tire_radius_m, dtype=float) * (1.0 - np.cos(alpha))
    return np.maximum(np.asarray(sinkage_m, dtype=float) - onset, 0.0)
