"""
Soil compaction law: virgin compression curve, rebound and deformation time constant.

Densities are in kg/m^3 and stresses in Pa inside (1 g/cm^3 = 1000 kg/m^3).

The law, per soil element, with state (density rho, plastic density rho_p and
the largest stress ever applied sigma_pc):

- equilibrium density at stress sigma:
  ``rho_eq = max(rho_p + R_b * min(1, sigma / sigma_pc), rho_vcc(sigma))``,
  i.e. the elastic rebound branch below the largest earlier stress and the
  virgin compression curve (Eq. 3) above it;
- the density relaxes toward ``rho_eq`` with the deformation time constant tau
  (first order, integrated exactly over a step);
- while the virgin curve is the target, the plastic density keeps what was
  reached: ``rho_p = max(rho_p, rho - R_b * min(1, sigma / sigma_pc))``.

So loading past sigma_pc follows the virgin curve, unloading recovers the
rebound constant R_b, and reloading below sigma_pc adds no permanent compaction
once the element has reached equilibrium. Because loading by a passing tire
is shorter than tau, an element under repeated passes climbs toward the virgin
curve pass by pass, which is the mechanism behind the paper's per-pass and
speed results (Section 4.1).

References
----------
.. [1] Bailey, A. C., Johnson, C. E. (1989). A soil compaction model for cylindrical
   stress states. Trans. ASAE 32(3), 822-825.
.. [2] Larson, W. E., Gupta, S. C., Useche, R. A. (1980). Compression of
   agricultural soils from eight soil orders. Soil Sci. Soc. Am. J. 44, 450-457.

"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    'CompactionLaw',
    'virgin_compression_density',
    'compaction_step',
    'compaction_power_w',
]

_SMALL_STRESS_PA = 1.0


def virgin_compression_density(
    stress_pa: ArrayLike,
    reference_density_kg_m3: float,
    reference_stress_pa: float,
    compression_index_kg_m3: float,
    saturation: ArrayLike,
    reference_saturation: float,
    saturation_slope_kg_m3: float,
) -> NDArray[np.float64]:
    """
    Bulk density on the virgin compression curve, shifted by saturation (paper Eq. 3).

    ``rho = [rho_k + S_T (S_1 - S_k)] + C log10(sigma_a / sigma_k)``, written here
    with S_1 the soil's degree of saturation and S_k the saturation at which the
    reference point (rho_k, sigma_k) was measured, so that a wetter soil (S_T > 0)
    compacts to a higher density at a given stress, the trend of the paper's Fig. 8.

    Parameters
    ----------
    stress_pa : array_like
        Applied normal stress sigma_a, > 0 [Pa].
    reference_density_kg_m3 : float
        Density rho_k on the curve at the reference stress [kg/m^3].
    reference_stress_pa : float
        Reference stress sigma_k [Pa].
    compression_index_kg_m3 : float
        Compression index C, density gained per decade of stress [kg/m^3].
    saturation : array_like
        Degree of saturation of the soil S_1 [-] (0..1).
    reference_saturation : float
        Degree of saturation S_k of the reference curve [-] (0..1).
    saturation_slope_kg_m3 : float
        S_T, density change per unit degree of saturation at a given stress [kg/m^3].

    Returns
    -------
    numpy.ndarray
        Bulk density [kg/m^3].

    References
    ----------
    Paper Eq. (3); [1], [2].

    """
    sigma = np.maximum(np.asarray(stress_pa, dtype=float), _SMALL_STRESS_PA)
    shift = saturation_slope_kg_m3 * (np.asarray(saturation, dtype=float) - reference_saturation)
    return (
        reference_density_kg_m3
        + shift
        + compression_index_kg_m3 * np.log10(sigma / reference_stress_pa)
    )


@dataclass(frozen=True)
class CompactionLaw:
    """
    Constants of the compaction law for one soil.

    Every field may also be an array that broadcasts with the element arrays,
    to integrate several soils at once (the paper's calibration does).

    Attributes
    ----------
    reference_density_kg_m3 : float
        rho_k on the virgin curve at ``reference_stress_pa`` and
        ``reference_saturation`` [kg/m^3].
    reference_stress_pa : float
        sigma_k [Pa].
    compression_index_kg_m3 : float
        C [kg/m^3 per decade].
    saturation : float
        Degree of saturation of the soil [-].
    reference_saturation : float
        Saturation of the reference curve [-].
    saturation_slope_kg_m3 : float
        S_T [kg/m^3 per unit saturation].
    rebound_kg_m3 : float
        Rebound constant R_b [kg/m^3].
    time_constant_s : float
        Deformation time constant tau [s].

    """

    reference_density_kg_m3: float
    reference_stress_pa: float
    compression_index_kg_m3: float
    saturation: float
    reference_saturation: float
    saturation_slope_kg_m3: float
    rebound_kg_m3: float
    time_constant_s: float

    def virgin_density(self, stress_pa: ArrayLike) -> NDArray[np.float64]:
        """Density on this soil's virgin compression curve at ``stress_pa`` [kg/m^3]."""
        return virgin_compression_density(
            stress_pa,
            self.reference_density_kg_m3,
            self.reference_stress_pa,
            self.compression_index_kg_m3,
            self.saturation,
            self.reference_saturation,
            self.saturation_slope_kg_m3,
        )


def compaction_step(
    density_kg_m3: NDArray,
    plastic_density_kg_m3: NDArray,
    max_stress_pa: NDArray,
    stress_pa: NDArray,
    dt_s: float,
    law: CompactionLaw,
) -> tuple[NDArray, NDArray, NDArray]:
    """
    Advance the density of soil elements by one step under a known stress.

    Parameters
    ----------
    density_kg_m3 : numpy.ndarray
        Current bulk density rho [kg/m^3].
    plastic_density_kg_m3 : numpy.ndarray
        Permanent (fully unloaded) density rho_p [kg/m^3].
    max_stress_pa : numpy.ndarray
        Largest stress applied so far sigma_pc [Pa].
    stress_pa : numpy.ndarray
        Vertical stress during the step, tension counted as zero [Pa].
    dt_s : float
        Step length [s].
    law : CompactionLaw
        Soil constants.

    Returns
    -------
    tuple of numpy.ndarray
        New (density, plastic density, max stress), same shapes as the inputs.

    References
    ----------
    Paper Eq. (3), Sections 3.1.3-3.1.4 and 4.1 (tau = 0.2 s).

    """
    sigma = np.maximum(stress_pa, 0.0)
    sigma_pc = np.maximum(max_stress_pa, sigma)
    elastic_fraction = np.minimum(1.0, sigma / sigma_pc)
    elastic = plastic_density_kg_m3 + law.rebound_kg_m3 * elastic_fraction
    virgin = law.virgin_density(sigma)
    target = np.maximum(elastic, virgin)
    blend = 1.0 - np.exp(-dt_s / law.time_constant_s)
    density = density_kg_m3 + (target - density_kg_m3) * blend
    # Only compaction toward the virgin curve is permanent; elastic moves are recovered.
    plastic = np.where(
        virgin > elastic,
        np.maximum(plastic_density_kg_m3, density - law.rebound_kg_m3 * elastic_fraction),
        plastic_density_kg_m3,
    )
    return density, plastic, sigma_pc


def compaction_power_w(
    stress_pa: ArrayLike,
    old_density_kg_m3: ArrayLike,
    new_density_kg_m3: ArrayLike,
    volume_m3: ArrayLike,
    dt_s: float,
) -> NDArray[np.float64]:
    """
    Power that compresses soil elements: stress times volumetric strain rate times volume.

    With mass conserved, the volumetric strain over the step is
    ``ln(rho_new / rho_old)``. Expansion (rebound) is not credited back to the
    tire, so the power is never negative.

    Parameters
    ----------
    stress_pa : array_like
        Vertical stress during the step [Pa].
    old_density_kg_m3, new_density_kg_m3 : array_like
        Density before and after the step [kg/m^3].
    volume_m3 : array_like
        Element volume before the step [m^3].
    dt_s : float
        Step length [s].

    Returns
    -------
    numpy.ndarray
        Power per element, >= 0 [W].

    """
    strain = np.log(np.asarray(new_density_kg_m3) / np.asarray(old_density_kg_m3))
    return np.maximum(np.asarray(stress_pa), 0.0) * np.maximum(strain, 0.0) * volume_m3 / dt_s
