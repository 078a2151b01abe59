"""
The incumbent: semi-empirical motion resistance of a tire in fine-grained soil from cone index.

These are the WES/Brixius equations that the paper's physics model is meant to
replace; they are here only to be compared with it.

References
----------
.. [1] Brixius, W. W. (1987). Traction prediction equations for bias ply tires.
   ASAE Paper 87-1622.
.. [2] Turnage, G. W. (1972). Performance of soils under tire loads; Report 8,
   Application of test results to tire selection for off-road vehicles. WES TR 3-666.
.. [3] Wismer, R. D., Luth, H. J. (1973). Off-road traction prediction for wheeled
   vehicles. Trans. ASAE 17(1), 8-10.

"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    'brixius_mobility_number',
    'brixius_motion_resistance_ratio',
    'wes_clay_mobility_number',
    'wismer_luth_motion_resistance_ratio',
    'wismer_luth_wheel_numeric',
]


def wes_clay_mobility_number(
    cone_index_pa: ArrayLike,
    width_m: ArrayLike,
    diameter_m: ArrayLike,
    normal_load_n: ArrayLike,
    deflection_m: ArrayLike,
    section_height_m: ArrayLike,
) -> NDArray[np.float64]:
    """
    WES clay-mobility number of a tire, ``N_c = CI b d / W sqrt(delta/h) / (1 + b/(2d))``.

    Parameters
    ----------
    cone_index_pa : array_like
        Cone index (here the rating cone index RCI) [Pa].
    width_m, diameter_m : array_like
        Tire section width b and diameter d [m].
    normal_load_n : array_like
        Tire load W [N].
    deflection_m, section_height_m : array_like
        Tire deflection delta and section height h [m].

    Returns
    -------
    numpy.ndarray
        N_c [-].

    References
    ----------
    [2].

    """
    b = np.asarray(width_m)
    d = np.asarray(diameter_m)
    return (
        np.asarray(cone_index_pa)
        * b
        * d
        / np.asarray(normal_load_n)
        * np.sqrt(np.asarray(deflection_m) / np.asarray(section_height_m))
        / (1.0 + b / (2.0 * d))
    )


def wismer_luth_wheel_numeric(
    cone_index_pa: ArrayLike, width_m: ArrayLike, diameter_m: ArrayLike, normal_load_n: ArrayLike
) -> NDArray[np.float64]:
    """
    Wismer-Luth wheel numeric, ``C_n = CI b d / W``.

    Parameters
    ----------
    cone_index_pa : array_like
        Cone index [Pa].
    width_m, diameter_m : array_like
        Tire section width and diameter [m].
    normal_load_n : array_like
        Tire load [N].

    Returns
    -------
    numpy.ndarray
        C_n [-].

    References
    ----------
    [3].

    """
    return (
        np.asarray(cone_index_pa)
        * np.asarray(width_m)
        * np.asarray(diameter_m)
        / np.asarray(normal_load_n)
    )


def wismer_luth_motion_resistance_ratio(wheel_numeric: ArrayLike) -> NDArray[np.float64]:
    """
    Towed motion resistance ratio, ``1.2 / C_n + 0.04``, of the Wismer-Luth wheel numeric.

    The fit was made for ``C_n = CI b d / W`` (:func:`wismer_luth_wheel_numeric`),
    not for the WES clay-mobility number, whose deflection and aspect terms
    make it smaller.

    Parameters
    ----------
    wheel_numeric : array_like
        C_n [-].

    Returns
    -------
    numpy.ndarray
        Motion resistance / load [-].

    References
    ----------
    [3].

    """
    return 1.2 / np.asarray(wheel_numeric, dtype=float) + 0.04


def brixius_mobility_number(
    cone_index_pa: ArrayLike,
    width_m: ArrayLike,
    diameter_m: ArrayLike,
    normal_load_n: ArrayLike,
    deflection_m: ArrayLike,
    section_height_m: ArrayLike,
) -> NDArray[np.float64]:
    """
    Brixius mobility number, ``B_n = CI b d / W (1 + 5 delta/h) / (1 + 3 b/d)``.

    Parameters
    ----------
    cone_index_pa : array_like
        Cone index [Pa].
    width_m, diameter_m : array_like
        Tire section width and diameter [m].
    normal_load_n : array_like
        Tire load [N].
    deflection_m, section_height_m : array_like
        Tire deflection and section height [m].

    Returns
    -------
    numpy.ndarray
        B_n [-].

    References
    ----------
    [1].

    """
    b = np.asarray(width_m)
    d = np.asarray(diameter_m)
    return (
        np.asarray(cone_index_pa)
        * b
        * d
        / np.asarray(normal_load_n)
        * (1.0 + 5.0 * np.asarray(deflection_m) / np.asarray(section_height_m))
        / (1.0 + 3.0 * b / d)
    )


def brixius_motion_resistance_ratio(
    mobility_number: ArrayLike, slip: ArrayLike = 0.0
) -> NDArray[np.float64]:
    """
    Brixius motion resistance ratio, ``1/B_n + 0.04 + 0.5 s / sqrt(B_n)``.

    Parameters
    ----------
    mobility_number : array_like
        B_n [-].
    slip : array_like, default 0.0
        Wheel slip [-].

    Returns
    -------
    numpy.ndarray
        Motion resistance / load [-].

    References
    ----------
    [1].

    """
    bn = np.asarray(mobility_number, dtype=float)
    return 1.0 / bn + 0.04 + 0.5 * np.asarray(slip) / np.sqrt(bn)
