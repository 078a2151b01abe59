"""
Loading: the contact patches of one step and the stresses they put on soil elements.

Per wheel, the contact model (``vehicle.contact_model``) gives a patch in the
world frame and the pressure over it:

- ``uniform`` (the paper's reading): the wheel load spread evenly over the flat
  patch of :func:`terrain_soil.physics.contact_patch`, which grows with sinkage;
  the patch's sinkage is the last step's (the rut). A rigid wheel (deflection 0)
  presses only the front arc, which is zero at zero sinkage: its patch is taken at
  no less than the sinkage at which the soil carries the load
  (:func:`terrain_soil.physics.equilibrium_sinkage_m`, solved each step from the
  last step's root with the one-element-per-layer column of
  :func:`terrain_soil.physics.column_compression_m` under this module's stress
  measure averaged over Gauss points of the patch); the reported sinkage stays the
  grid's compression. A deflected tire keeps the last step's sinkage alone (the
  calibrated model: the static balance would lengthen the Stryker's patch, because
  at speed the soil compresses less than at rest, and move its energies by 4 %);
- ``keller2005``: Keller's (2005) footprint and stress profile, as SoilFlex
  implements them (:mod:`terrain_soil.physics.footprint`), split into cells of
  uniform mean pressure so that each cell is integrated exactly; its length
  does not depend on sinkage and it is centred below the axle.

The horizontal tractions the soil carries (the reaction of the tire's forces)
are spread over the same patch in proportion to the pressure. :class:`Loading`
evaluates the stress of a set of patches at points given in each patch's frame;
the model calls it for its stencil elements, and
:meth:`terrain_soil.core.model.TerrainModel.sigma_z_at` for any point, so both
see the same numbers.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import functools
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from terrain_soil import physics
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.patch_stress import uniform_patch_sigma_z
from terrain_soil.core.soil_codes import compaction_law

__all__ = ['FOOTPRINT_CELLS', 'Loading', 'Patches']

#: Gauss-Legendre points (3 x 3) of the patch at which the equilibrium solve averages the
#: stress of each layer, as fractions of the half length and half width, and weights [-].
_GAUSS_POINTS = np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GAUSS_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 18.0

#: Cells of the keller2005 footprint along its length and across its width on the grid:
#: odd, so that a cell sits on the centre lines; sigma_z under the Stryker tire's centre
#: within 0.5-1.5 % of a 61 x 31 split at 1.25-20 cm (25 x 13, the physics default, is
#: within 0.3 % but costs seven times as much) [-].
FOOTPRINT_CELLS = (13, 7)


@dataclass(frozen=True)
class Patches:
    """
    The contact patches of every wheel in one step (world frame).

    Attributes
    ----------
    centre_x_m, centre_y_m : numpy.ndarray
        Patch centres, (wheels,) [m].
    cos_heading, sin_heading : numpy.ndarray
        Patch heading, (wheels,) [-].
    length_m : numpy.ndarray
        Extent along the heading, (wheels,) [m].
    width_m : float
        Extent across [m].
    area_m2 : numpy.ndarray
        Loaded area, (wheels,) [m^2].
    pressure_pa : numpy.ndarray
        Mean normal pressure, load over area, (wheels,) [Pa].
    shear_x_pa, shear_y_pa : numpy.ndarray
        Mean tractions on the soil along and across the heading, (wheels,) [Pa].
    cells : FootprintCells or None
        ``None`` for a uniform patch; else the loaded cells of the footprint
        (centres from the patch centre, size, mean pressure of each).
    equilibrium : EquilibriumSinkage or None
        A rigid wheel's load-balance solve of this step (else None).

    """

    centre_x_m: NDArray
    centre_y_m: NDArray
    cos_heading: NDArray
    sin_heading: NDArray
    length_m: NDArray
    width_m: float
    area_m2: NDArray
    pressure_pa: NDArray
    shear_x_pa: NDArray
    shear_y_pa: NDArray
    cells: physics.FootprintCells | None = None
    equilibrium: physics.EquilibriumSinkage | None = None

    def frame(self, x_m: NDArray, y_m: NDArray) -> tuple[NDArray, NDArray]:
        """World points (points,) in every patch frame: (xi, eta), (wheels, points) [m]."""
        dx = np.asarray(x_m, dtype=float)[None, :] - self.centre_x_m[:, None]
        dy = np.asarray(y_m, dtype=float)[None, :] - self.centre_y_m[:, None]
        c, s = self.cos_heading[:, None], self.sin_heading[:, None]
        return c * dx + s * dy, c * dy - s * dx


class Loading:
    """
    The contact model and the stress measure of one parameter set.

    Parameters
    ----------
    params : TerrainParams
        Reads the tire, ``vehicle.contact_model``, ``soil.concentration_factor``,
        ``soil.compaction_stress``, ``model.cerruti`` and, for the equilibrium
        sinkage of a rigid wheel, the layers and the soil's compaction law.

    """

    def __init__(self, params: TerrainParams) -> None:
        v = params.values
        self.contact_model = v['vehicle.contact_model']
        self.concentration = v['soil.concentration_factor']
        self.measure = v['soil.compaction_stress']
        self.cerruti = bool(v['model.cerruti'])
        self.radius_m = params.tire_radius_m
        self.width_m = v['vehicle.tire_width_m']
        self.deflection_m = v['vehicle.tire_deflection_m']
        self._footprint = None
        self._cells = None
        self._equilibrium_m = None
        #: A rigid wheel's uniform patch comes from the load balance (module docstring).
        self.rigid = self.contact_model == 'uniform' and self.deflection_m == 0.0
        if self.contact_model == 'uniform':
            bottoms = np.asarray(v['grid.layer_bottoms_m'], dtype=float)
            tops = np.concatenate(([0.0], bottoms[:-1]))
            self._layer_thickness_m = bottoms - tops
            self._layer_depth_m = 0.5 * (bottoms + tops)
            self._column = (
                params.bulk_density_kg_m3, params.preconsolidation_stress_pa,
                compaction_law(params),
            )
        if self.rigid:
            # A patch for the results before the first step: the equal shares of the weight.
            loads = np.full(len(params.wheel_names), params.wheel_load_n)
            self._equilibrium_m = self.equilibrium_sinkage(loads).sinkage_m
        if self.contact_model == 'keller2005':
            self._footprint = physics.keller_footprint(
                params.wheel_load_n,
                v['vehicle.tire_diameter_m'],
                self.width_m,
                params.inflation_pressure_pa,
                params.recommended_inflation_pressure_pa,
            )
            cells = physics.footprint_cells(self._footprint, *FOOTPRINT_CELLS)
            loaded = cells.pressure_pa > 0.0
            self._cells = dataclasses.replace(
                cells,
                x_m=cells.x_m[loaded],
                y_m=cells.y_m[loaded],
                pressure_pa=cells.pressure_pa[loaded],
            )

    @property
    def footprint(self):
        """Return the Keller footprint of the wheel load (None for the uniform patch)."""
        return self._footprint

    def equilibrium_sinkage(self, load_n: NDArray) -> physics.EquilibriumSinkage:
        """
        Solve for the sinkage at which the soil carries each uniform patch's load.

        Warm-started from the last solve when the wheel count is the same. The soil
        is the parameters' (undisturbed, without a map's codes).

        Parameters
        ----------
        load_n : numpy.ndarray
            Normal load of each wheel, (wheels,) [N].

        Returns
        -------
        EquilibriumSinkage

        """
        guess = self._equilibrium_m
        if guess is not None and np.shape(guess) != np.shape(load_n):
            guess = None
        return physics.equilibrium_sinkage_m(
            load_n, self.radius_m, self.width_m, self.deflection_m,
            self._column_compression_m, guess,
        )

    def _column_compression_m(self, pressure_pa: NDArray, length_m: NDArray) -> NDArray:
        """Equilibrium compression of the undisturbed layers under uniform patches [m]."""
        g = _GAUSS_POINTS
        xi = np.repeat(g, 3)[None, :] * (0.5 * length_m)[:, None]
        eta = np.tile(g, 3)[None, :] * (0.5 * self.width_m)
        weights = np.outer(_GAUSS_WEIGHTS, _GAUSS_WEIGHTS).reshape(-1)
        n_layers, n_points = len(self._layer_depth_m), len(weights)
        xi = np.repeat(xi, n_layers, axis=1)
        eta = np.broadcast_to(np.repeat(eta, n_layers, axis=1), xi.shape)
        depth = np.broadcast_to(np.tile(self._layer_depth_m, n_points), xi.shape)
        zeros = np.zeros(len(pressure_pa))
        if self.measure == 'vertical':
            uniform = self._uniform_sigma_z
        else:
            uniform = self._uniform_mean_stress
        stress = uniform(pressure_pa, zeros, zeros, length_m, self.width_m, xi, eta, depth)
        # (wheels, points, layers) -> the patch mean of each layer's stress.
        layer_stress = np.einsum(
            'p,wpl->wl', weights, np.asarray(stress).reshape(-1, n_points, n_layers)
        )
        return physics.column_compression_m(layer_stress, self._layer_thickness_m, *self._column)

    def contact(self, sinkage_m: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """
        Contact length, forward offset of the patch centre and loaded area at a sinkage.

        A rigid wheel's patch is taken at no less than the last equilibrium sinkage
        (:meth:`equilibrium_sinkage`, module docstring).

        Returns
        -------
        tuple of numpy.ndarray
            (length [m], offset [m], area [m^2]), each (wheels,).

        """
        if self._footprint is None:
            floor = self._equilibrium_m
            if floor is not None and np.shape(floor) == np.shape(sinkage_m):
                sinkage_m = np.maximum(sinkage_m, floor)
            length, offset = physics.contact_patch(sinkage_m, self.radius_m, self.deflection_m)
            return length, offset, length * self.width_m
        fp = self._footprint
        shape = np.shape(sinkage_m)
        return (
            np.full(shape, fp.length_m),
            np.zeros(shape),
            np.full(shape, fp.area_m2),
        )

    def patches(
        self,
        x_m: NDArray,
        y_m: NDArray,
        heading_rad: NDArray,
        sinkage_m: NDArray,
        load_n: NDArray,
        force_x_n: NDArray,
        force_y_n: NDArray,
    ) -> Patches:
        """Build the patches of wheels at their centres, carrying their last forces."""
        equilibrium = None
        if self.rigid:
            equilibrium = self.equilibrium_sinkage(np.asarray(load_n, dtype=float))
            self._equilibrium_m = equilibrium.sinkage_m
        length, offset, area = self.contact(sinkage_m)
        c, s = np.cos(heading_rad), np.sin(heading_rad)
        if self.cerruti:
            # The soil carries the reaction of the forces the tire receives.
            tx, ty = -force_x_n / area, -force_y_n / area
        else:
            tx = ty = np.zeros(len(length))
        return Patches(
            centre_x_m=x_m + offset * c,
            centre_y_m=y_m + offset * s,
            cos_heading=c,
            sin_heading=s,
            length_m=length,
            width_m=self.width_m,
            area_m2=area,
            pressure_pa=load_n / area,
            shear_x_pa=tx,
            shear_y_pa=ty,
            cells=self._cells,
            equilibrium=equilibrium,
        )

    # --- stresses ------------------------------------------------------------------
    def sigma_z(self, patches: Patches, xi: NDArray, eta: NDArray, depth: NDArray) -> NDArray:
        """Vertical stress of every patch at points in its frame, (wheels, points) [Pa]."""
        return self._over_cells(patches, xi, eta, depth, self._uniform_sigma_z)

    def sigma_z_at(
        self, patches: Patches | None, x_m: ArrayLike, y_m: ArrayLike, depth_m: ArrayLike
    ) -> NDArray:
        """Vertical stress of all ``patches`` at world points, broadcast shape; 0 without [Pa]."""
        x, y, z = np.broadcast_arrays(
            np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float),
            np.asarray(depth_m, dtype=float),
        )
        if patches is None:
            return np.zeros(x.shape)
        xi, eta = patches.frame(x.ravel(), y.ravel())
        depth = np.broadcast_to(z.ravel(), xi.shape)
        return self.sigma_z(patches, xi, eta, depth).sum(axis=0).reshape(x.shape)

    def compaction_stress(
        self,
        patches: Patches,
        xi: NDArray,
        eta: NDArray,
        depth: NDArray,
        setting: tuple[float, str] | None = None,
    ) -> NDArray:
        """
        Return the stress that drives compaction (``soil.compaction_stress``) [Pa].

        ``setting`` is another soil's (concentration factor, compaction stress); the
        parameters' by default.
        """
        nu, measure = setting or (self.concentration, self.measure)
        if measure == 'vertical':
            uniform = functools.partial(self._uniform_sigma_z, concentration=nu)
        else:
            uniform = functools.partial(self._uniform_mean_stress, concentration=nu)
        return self._over_cells(patches, xi, eta, depth, uniform)

    def _over_cells(self, patches, xi, eta, depth, uniform: Callable) -> NDArray:
        p, tx, ty = patches.pressure_pa, patches.shear_x_pa, patches.shear_y_pa
        if patches.cells is None:
            return uniform(p, tx, ty, patches.length_m, patches.width_m, xi, eta, depth)
        cells = patches.cells
        dtype = np.asarray(xi).dtype
        total = np.zeros(np.shape(xi), dtype=dtype)
        lengths = np.full(len(p), cells.length_m)
        for x0, y0, cell_pressure in zip(cells.x_m, cells.y_m, cells.pressure_pa):
            # The cell's share of the mean pressure, and of the mean tractions.
            f = cell_pressure / p
            total += uniform(
                p * f,
                tx * f,
                ty * f,
                lengths,
                cells.width_m,
                xi - dtype.type(x0),
                eta - dtype.type(y0),
                depth,
            )
        return total

    def _uniform_sigma_z(
        self, p, tx, ty, length, width, xi, eta, depth, concentration=None
    ) -> NDArray:
        """Vertical stress of uniform rectangles: Eq. 1 (any nu) and Eq. 2 (Cerruti)."""
        f = np.asarray(xi).dtype.type
        nu = self.concentration if concentration is None else concentration
        if f is np.float32 and nu == 3.0 and np.ndim(xi) == 2:
            # The grid's case: the same bits from a compiled kernel (core.patch_stress).
            return uniform_patch_sigma_z(p, tx, ty, length, width, xi, eta, depth)
        col = lambda a: np.asarray(a, dtype=f)[:, None]  # noqa: E731 - per-wheel column
        return physics.patch_sigma_z(
            col(p), col(tx), col(ty), col(length), f(width), xi, eta, depth,
            concentration=nu,
        )

    def _uniform_mean_stress(
        self, p, tx, ty, length, width, xi, eta, depth, concentration=None
    ) -> NDArray:
        """
        Mean normal stress of uniform rectangles (Froehlich's radial stresses, Soehne).

        As in SoilFlex, only the normal load enters: Froehlich's radial stress
        model has no horizontal point load.
        """
        f = np.asarray(xi).dtype.type
        p_mean = physics.froehlich_patch_mean_stress(
            p, length, width, xi, eta, depth,
            self.concentration if concentration is None else concentration,
        )
        return np.asarray(p_mean).astype(f, copy=False)
