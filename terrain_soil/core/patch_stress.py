"""
The grid's stress kernel: :func:`terrain_soil.physics.patch_sigma_z` fused for float32 rows.

The soil grid evaluates the vertical stress of uniform rectangular patches (Eq. 1 at
the Boussinesq concentration factor nu = 3, and Eq. 2 for the tractions) at every
stencil element of every wheel, in float32. NumPy spends some forty array passes on
that; here two compiled loops do the same arithmetic, in the same order and the same
type, around one NumPy ``arctan`` of the four corner angles (NumPy's, so that the
angles keep their bits). The result is bit for bit that of
:func:`~terrain_soil.physics.patch_sigma_z` (``test_patch_stress.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ['uniform_patch_sigma_z']

_F32 = np.float32
_INV_TWO_PI = _F32(1.0 / (2.0 * math.pi))


@numba.njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _corners(half_l, half_width, x, y, z):  # pragma: no cover - compiled
    """Return a point's offsets from the patch edges and their squares (both kernels')."""
    a1 = half_l - x
    a2 = -half_l - x
    b1 = half_width - y
    b2 = -half_width - y
    return a1, a2, b1, b2, z * z, a1 * a1, a2 * a2, b1 * b1, b2 * b2


@numba.njit(cache=True, nogil=True, error_model='numpy')
def _corner_angles(half_length, half_width, x, y, z, out):  # pragma: no cover - compiled
    """Write the arctan arguments of the four corners (11, 21, 12, 22) into ``out``."""
    one = np.float32(1.0)
    rows, width = x.shape
    for r in range(rows):
        half_l = half_length[r]
        for j in range(width):
            zj = z[r, j]
            a1, a2, b1, b2, zz, aa1, aa2, bb1, bb2 = _corners(
                half_l, half_width, x[r, j], y[r, j], zj
            )
            inv_z = one / zj
            out[0, r, j] = a1 * b1 * (one / np.sqrt(aa1 + bb1 + zz)) * inv_z
            out[1, r, j] = a2 * b1 * (one / np.sqrt(aa2 + bb1 + zz)) * inv_z
            out[2, r, j] = a1 * b2 * (one / np.sqrt(aa1 + bb2 + zz)) * inv_z
            out[3, r, j] = a2 * b2 * (one / np.sqrt(aa2 + bb2 + zz)) * inv_z


@numba.njit(cache=True, nogil=True, error_model='numpy')
def _combine(
    pressure, shear_x, shear_y, half_length, half_width, x, y, z, angle, scale, out
):  # pragma: no cover - compiled
    """Write sigma_z from the corner angles and the algebraic and traction terms."""
    one = np.float32(1.0)
    rows, width = x.shape
    for r in range(rows):
        half_l = half_length[r]
        p = pressure[r]
        tx = shear_x[r]
        ty = shear_y[r]
        for j in range(width):
            zj = z[r, j]
            a1, a2, b1, b2, zz, aa1, aa2, bb1, bb2 = _corners(
                half_l, half_width, x[r, j], y[r, j], zj
            )
            inv_az1 = one / (aa1 + zz)
            inv_az2 = one / (aa2 + zz)
            inv_bz1 = one / (bb1 + zz)
            inv_bz2 = one / (bb2 + zz)
            inv_r11 = one / np.sqrt(aa1 + bb1 + zz)
            inv_r12 = one / np.sqrt(aa1 + bb2 + zz)
            inv_r21 = one / np.sqrt(aa2 + bb1 + zz)
            inv_r22 = one / np.sqrt(aa2 + bb2 + zz)
            angles = angle[0, r, j] - angle[1, r, j] - angle[2, r, j] + angle[3, r, j]
            algebraic = zj * (
                a1 * b1 * inv_r11 * (inv_az1 + inv_bz1)
                - a2 * b1 * inv_r21 * (inv_az2 + inv_bz1)
                - a1 * b2 * inv_r12 * (inv_az1 + inv_bz2)
                + a2 * b2 * inv_r22 * (inv_az2 + inv_bz2)
            )
            along_x = inv_az1 * (b1 * inv_r11 - b2 * inv_r12) - inv_az2 * (
                b1 * inv_r21 - b2 * inv_r22
            )
            along_y = inv_bz1 * (a1 * inv_r11 - a2 * inv_r21) - inv_bz2 * (
                a1 * inv_r12 - a2 * inv_r22
            )
            out[r, j] = (p * (angles + algebraic) + zz * (tx * along_x + ty * along_y)) * scale


def uniform_patch_sigma_z(
    pressure_pa: NDArray,
    shear_x_pa: NDArray,
    shear_y_pa: NDArray,
    length_m: NDArray,
    width_m: float,
    x_m: NDArray,
    y_m: NDArray,
    depth_m: NDArray,
) -> NDArray:
    """
    Vertical stress of uniform patches at points in their frames, float32 (nu = 3).

    :func:`terrain_soil.physics.patch_sigma_z` with ``concentration=3.0`` for one row
    of points per patch, bit for bit, in fewer passes.

    Parameters
    ----------
    pressure_pa : numpy.ndarray
        Uniform normal pressure of each patch, (patches,) [Pa].
    shear_x_pa, shear_y_pa : numpy.ndarray
        Uniform tractions on the soil along and across each patch, (patches,) [Pa].
    length_m : numpy.ndarray
        Patch length along its heading, (patches,) [m].
    width_m : float
        Patch width [m].
    x_m, y_m : numpy.ndarray
        Points in each patch's frame, (patches, points) [m].
    depth_m : numpy.ndarray
        Depth of the points, > 0, (patches, points) [m].

    Returns
    -------
    numpy.ndarray
        sigma_z, compression positive, (patches, points), float32 [Pa].

    References
    ----------
    Paper Eqs. (1) and (2) integrated over the patch (see
    :func:`terrain_soil.physics.patch_sigma_z`).

    """
    x = np.ascontiguousarray(x_m, dtype=_F32)

    def fit(a: NDArray, shape: tuple) -> NDArray:
        a = np.asarray(a, dtype=_F32)
        return np.ascontiguousarray(a if a.shape == shape else np.broadcast_to(a, shape))

    def row(a: NDArray) -> NDArray:
        return fit(a, x.shape[:1])

    y = fit(y_m, x.shape)
    z = fit(depth_m, x.shape)
    half_length = _F32(0.5) * row(length_m)
    half_width = _F32(0.5) * _F32(width_m)
    angle = np.empty((4,) + x.shape, dtype=_F32)
    _corner_angles(half_length, half_width, x, y, z, angle)
    # A separate output: NumPy's vector arctan, as for the temporaries of patch_sigma_z.
    angle = np.arctan(angle)
    out = np.empty(x.shape, dtype=_F32)
    _combine(
        row(pressure_pa), row(shear_x_pa), row(shear_y_pa), half_length, half_width, x, y, z,
        angle, _INV_TWO_PI, out,
    )
    return out
