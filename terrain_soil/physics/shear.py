"""
Shear stress-displacement relation of Janosi and Hanamoto and the thrust it gives.

References
----------
.. [1] Janosi, Z., Hanamoto, B. (1961). The analytical determination of drawbar pull
   as a function of slip for tracked vehicles in deformable soils. Proc. 1st Int.
   Conf. ISTVS, Turin.
.. [2] Wong, J. Y. (2008). Theory of Ground Vehicles, 4th ed., Wiley, Sec. 2.4-2.5.

"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ['janosi_hanamoto_shear_stress', 'janosi_hanamoto_thrust']


def janosi_hanamoto_shear_stress(
    normal_stress_pa: ArrayLike,
    shear_displacement_m: ArrayLike,
    cohesion_pa: ArrayLike,
    friction_angle_rad: ArrayLike,
    shear_modulus_m: ArrayLike,
) -> NDArray[np.float64]:
    """
    Shear stress mobilized by a shear displacement (paper Eq. 4).

    ``tau = (c + sigma tan(phi)) (1 - exp(-|j| / K))``, signed like j.

    Parameters
    ----------
    normal_stress_pa : array_like
        Normal stress sigma on the shear surface [Pa].
    shear_displacement_m : array_like
        Shear displacement j [m].
    cohesion_pa : array_like
        Cohesion c [Pa].
    friction_angle_rad : array_like
        Angle of internal friction phi [rad].
    shear_modulus_m : array_like
        Shear deformation modulus K [m].

    Returns
    -------
    numpy.ndarray
        Shear stress tau [Pa].

    References
    ----------
    Paper Eq. (4); [1].

    """
    j = np.asarray(shear_displacement_m, dtype=float)
    tau_max = np.asarray(cohesion_pa) + np.asarray(normal_stress_pa) * np.tan(friction_angle_rad)
    return np.sign(j) * tau_max * -np.expm1(-np.abs(j) / np.asarray(shear_modulus_m))


def janosi_hanamoto_thrust(
    normal_load_n: ArrayLike,
    contact_area_m2: ArrayLike,
    contact_length_m: ArrayLike,
    slip: ArrayLike,
    cohesion_pa: ArrayLike,
    friction_angle_rad: ArrayLike,
    shear_modulus_m: ArrayLike,
) -> NDArray[np.float64]:
    """
    Thrust of a contact patch at a given slip: Eq. 4 integrated along the patch.

    The shear displacement grows linearly from 0 at the front to ``i l`` at the
    rear, so ``F = (c A + W tan(phi)) [1 - K / (i l) (1 - exp(-i l / K))]`` [2],
    signed like the slip i.

    Parameters
    ----------
    normal_load_n : array_like
        Normal load W [N].
    contact_area_m2 : array_like
        Contact area A [m^2].
    contact_length_m : array_like
        Contact length l [m].
    slip : array_like
        Longitudinal slip i, positive when driving [-].
    cohesion_pa, friction_angle_rad, shear_modulus_m : array_like
        Soil c [Pa], phi [rad], K [m].

    Returns
    -------
    numpy.ndarray
        Thrust along the direction of travel, signed like the slip [N].

    References
    ----------
    Paper Eq. (4); [2], Eq. 2.56.

    """
    s = np.asarray(slip, dtype=float)
    k = np.asarray(shear_modulus_m, dtype=float)
    jl = np.abs(s) * np.asarray(contact_length_m, dtype=float)
    capacity = np.asarray(cohesion_pa) * np.asarray(contact_area_m2) + np.asarray(
        normal_load_n
    ) * np.tan(friction_angle_rad)
    ratio = np.where(jl > 1e-12, jl / k, 1.0)
    mobilized = np.where(jl > 1e-12, 1.0 + np.expm1(-ratio) / ratio, 0.0)
    return np.sign(s) * capacity * mobilized
