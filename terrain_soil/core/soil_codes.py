"""
Terrain codes on the soil grid: a small integer per column and the soil of each code.

A terrain-code map (:mod:`terrain_soil.core.terrain_map`) gives every column of the
grid a code when its tile is first allocated; the grid stores the code's *index* in
:attr:`SoilCodes.codes` (0: outside the map, the parameters' own soil), as ``uint8``
for up to 256 indices and ``uint16`` beyond. The physics then gathers per-element
soil values by index: each element compacts by its own soil's law (Eq. 3), and shear
and bulldozing (Eqs. 4-6) use the soil under each patch, weighted by the share of the
patch's surface elements of each code.

A code may set every soil value. Its undisturbed bulk density fills its columns when
their tile is allocated (and so sets each layer's mass and the rut depth); its
deformation time constant sets the lazy rebound of its untouched elements; its
concentration factor and compaction stress measure set the stress at its elements:
each element carries the stress of the step's loads computed with its own soil's
factor (Froehlich's half-space of that soil), so that a patch over a boundary loads
each side as that side's soil spreads it. Only ``soil.map_file`` is one for all.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any, Mapping

import numba
import numpy as np
from numpy.typing import NDArray
from terrain_soil import physics
from terrain_soil.core.params import ParamError, ParamSpec, SCHEMA, TerrainParams
from terrain_soil.core.terrain_map import load_terrain_map, TerrainMap, TerrainMapError

__all__ = [
    'CODE_PARAMETER_PREFIX', 'ShearSoil', 'SoilCodes', 'code_parameter_spec',
    'code_parameter_specs', 'compaction_law', 'element_codes', 'load_soil_codes',
    'split_code_changes', 'surface_counts',
]

#: Prefix of the per-code parameters, ``terrain.codes.<name>.<key>``.
CODE_PARAMETER_PREFIX = 'terrain.codes.'
# The soil keys a code parameter may change at run time.
_CODE_KEYS = ('saturation_pct',)
_SOIL_SPECS = {s.name: s for s in SCHEMA}

# Soil parameters that one grid holds for all codes.
_SHARED = ('soil.map_file',)


def compaction_law(params: TerrainParams) -> physics.CompactionLaw:
    """
    Build the compaction law of the soil in ``params`` (SI units).

    The virgin compression curve passes through (preconsolidation stress, bulk
    density + rebound) at the reference saturation: the undisturbed soil has
    carried the preconsolidation stress and rebounded from it. The water content
    is the one of the undisturbed soil at its saturation; the density stays
    2 % of air-filled porosity below the zero-air-voids line of that water content
    (:mod:`terrain_soil.physics.compaction`).
    """
    rebound = params.rebound_kg_m3
    law = physics.CompactionLaw(
        reference_density_kg_m3=params.bulk_density_kg_m3 + rebound,
        reference_stress_pa=params.preconsolidation_stress_pa,
        compression_index_kg_m3=params.compression_index_kg_m3,
        saturation=params.saturation,
        reference_saturation=params.reference_saturation,
        saturation_slope_kg_m3=params.saturation_slope_kg_m3,
        rebound_kg_m3=rebound,
        time_constant_s=params['soil.time_constant_s'],
    )
    return law.with_air_voids_limit(params.particle_density_kg_m3, params.bulk_density_kg_m3)


@dataclass(frozen=True)
class ShearSoil:
    """
    The soil values of shear and bulldozing (Eqs. 4-6), scalars or one per wheel.

    Attributes
    ----------
    cohesion_pa : float or numpy.ndarray
        Cohesion c [Pa].
    friction_angle_rad : float or numpy.ndarray
        Angle of internal friction phi [rad].
    shear_modulus_m : float or numpy.ndarray
        Shear deformation modulus K [m].
    unit_weight_n_per_m3 : float or numpy.ndarray
        Unit weight gamma [N/m^3].

    """

    cohesion_pa: float | NDArray
    friction_angle_rad: float | NDArray
    shear_modulus_m: float | NDArray
    unit_weight_n_per_m3: float | NDArray

    @classmethod
    def from_params(cls, params: TerrainParams) -> ShearSoil:
        """Take the shear soil of ``params`` (SI units)."""
        return cls(
            params.cohesion_pa,
            params.friction_angle_rad,
            params['soil.shear_modulus_m'],
            params.unit_weight_n_per_m3,
        )


@numba.njit(cache=True, nogil=True)
def element_codes(code_index, index, per_tile, element_column):  # pragma: no cover - compiled
    """
    Return the code index of grid elements: their column's (a coarse one's anchor's).

    ``code_index`` is the grid's (tiles, cells) array and ``index`` the flat element
    indices, ``tile * per_tile + element`` with the anchor column of each element of
    a tile in ``element_column`` (:class:`terrain_soil.core.grid_layout.TileLayout`).
    """
    out = np.empty(index.shape[0], dtype=np.intp)
    for i in range(index.shape[0]):
        e = index[i]
        tile = e // per_tile
        out[i] = code_index[tile, element_column[e - tile * per_tile]]
    return out


@numba.njit(cache=True, nogil=True)
def _surface_counts(
    near, layer, valid, xi, eta, half_length, half_width, inverse, u_code, counts
):  # pragma: no cover - compiled
    m = layer.shape[1]
    for i in range(near.shape[0]):
        p = near[i]
        r = p // m
        j = p - r * m
        if (
            layer[r, j] == 0
            and valid[r, j] > 0
            and abs(xi[r, j]) <= half_length[r]
            and abs(eta[r, j]) <= half_width[r]
        ):
            counts[r, u_code[inverse[p]]] += 1


def surface_counts(
    near: NDArray,
    layer: NDArray,
    valid: NDArray,
    xi: NDArray,
    eta: NDArray,
    length_m: NDArray,
    width_m: NDArray,
    inverse: NDArray,
    u_code: NDArray,
    n_codes: int,
) -> NDArray:
    """
    Count the top-layer cells of each code inside each wheel's contact patch.

    Parameters
    ----------
    near : numpy.ndarray
        Flat indices of the stencil entries that can overlap their patch [-].
    layer, valid : numpy.ndarray
        Layer index and validity of each (wheel, entry) [-].
    xi, eta : numpy.ndarray
        Entry positions in the patch frames, (wheels, entries) [m].
    length_m, width_m : numpy.ndarray
        Patch length and width, per wheel or one for all [m].
    inverse : numpy.ndarray
        For every (wheel, entry), its position among the distinct elements [-].
    u_code : numpy.ndarray
        Code index of each distinct element [-].
    n_codes : int
        Number of code indices [-].

    Returns
    -------
    numpy.ndarray
        (wheels, code indices) counts, as float64 [-].

    """
    n = layer.shape[0]
    half = np.empty((2, n))
    half[0] = length_m
    half[1] = width_m
    half *= 0.5
    counts = np.zeros((n, n_codes))
    _surface_counts(near, layer, valid, xi, eta, half[0], half[1], inverse, u_code, counts)
    return counts


class SoilCodes:
    """
    The soils of a terrain-code map, by code index, built on the parameters' soil.

    Parameters
    ----------
    terrain_map : TerrainMap
        The validated map.
    params : TerrainParams
        The parameters; their ``soil.*`` is the base of every code and code 0's soil.

    Raises
    ------
    TerrainMapError
        For a code whose soil is inconsistent with the parameters, or that changes a
        value the grid holds once for all codes (see the module docstring).

    """

    def __init__(
        self,
        terrain_map: TerrainMap,
        params: TerrainParams,
        overrides: Mapping[int, Mapping[str, Any]] | None = None,
    ) -> None:
        self.terrain_map = terrain_map
        #: Run-time changes of the codes' soils, ``code -> {soil.<key>: value}``.
        self.overrides = {int(c): dict(v) for c, v in (overrides or {}).items()}
        codes = (0, *sorted(terrain_map.codes))
        #: Terrain code of each index; index 0 is code 0 (outside the map) [-].
        self.codes = np.array(codes, dtype=np.int64)
        #: Storage type of the per-column indices.
        self.dtype = np.dtype(np.uint8 if len(codes) <= 256 else np.uint16)
        self._lut = np.zeros(int(self.codes.max()) + 1, dtype=self.dtype)
        self._lut[self.codes] = np.arange(len(codes), dtype=self.dtype)
        self.params = [
            params.replace({**terrain_map.soil_params(c, params.values),
                            **self.overrides.get(c, {})})
            for c in codes
        ]
        for code, p in zip(codes[1:], self.params[1:]):
            changed = [k for k in _SHARED if p[k] != params[k]]
            if changed:
                raise TerrainMapError(
                    f'{terrain_map.source}: terrain code {code} '
                    f'({terrain_map.codes[code].name}) changes {", ".join(changed)}, which the '
                    'grid holds once for all codes; set it in the parameters instead'
                )
        #: Compaction law and shear soil of each index.
        self.laws = laws = [compaction_law(p) for p in self.params]
        self.shear = shear = [ShearSoil.from_params(p) for p in self.params]
        #: Undisturbed bulk density and deformation time constant of each index [kg/m^3, s].
        self.initial_density_kg_m3 = np.array([p.bulk_density_kg_m3 for p in self.params])
        self.time_constant_s = np.array([p['soil.time_constant_s'] for p in self.params])
        #: True when the codes' undisturbed densities differ (per-element masses apply).
        self.density_varies = bool(np.ptp(self.initial_density_kg_m3) > 0.0)
        #: Distinct (concentration factor, compaction stress) pairs and each index's pair.
        stress = [(p['soil.concentration_factor'], p['soil.compaction_stress'])
                  for p in self.params]
        self.stress_settings = list(dict.fromkeys(stress))
        self.stress_group = np.array([self.stress_settings.index(s) for s in stress], np.intp)
        #: True when every code has the parameters' own soil: the scalar path applies.
        self.uniform = (
            all(law == laws[0] for law in laws)
            and all(s == shear[0] for s in shear)
            and len(self.stress_settings) == 1
        )
        # Only the law fields that differ between codes are gathered per element.
        self._law_fields = {
            f.name: np.array([getattr(law, f.name) for law in laws], dtype=float)
            for f in fields(physics.CompactionLaw)
            if any(getattr(law, f.name) != getattr(laws[0], f.name) for law in laws)
        }
        self._law_kwargs = {
            f.name: getattr(laws[0], f.name)
            for f in fields(physics.CompactionLaw)
            if f.name not in self._law_fields
        }
        self._shear = np.array(
            [[getattr(s, f.name) for f in fields(ShearSoil)] for s in shear], dtype=float
        )
        #: Largest stress the undisturbed soil of each index has carried [Pa].
        self.initial_max_stress_pa = np.array(
            [p.preconsolidation_stress_pa for p in self.params], dtype=float
        )

    @property
    def relaxation_time_s(self) -> float | NDArray:
        """Deformation time constant: one for all when the codes share it, else per index [s]."""
        tau = self.time_constant_s
        return float(tau[0]) if np.ptp(tau) == 0.0 else tau

    def compaction_stress(
        self,
        loading: Any,
        u_code: NDArray,
        inverse: NDArray,
        stress_args: tuple,
    ) -> NDArray:
        """
        Return the compaction stress of every (wheel, entry), by its element's soil.

        Parameters
        ----------
        loading : terrain_soil.core.loading.Loading
            The contact model; its ``compaction_stress`` is called once per distinct
            (concentration factor, stress measure) among the step's elements.
        u_code, inverse : numpy.ndarray
            Code index of each distinct element, and each entry's element [-].
        stress_args : tuple
            (patches, xi, eta, depth) of ``Loading.compaction_stress``.

        Returns
        -------
        numpy.ndarray
            (wheels, entries) stress [Pa].

        """
        if len(self.stress_settings) == 1:
            return loading.compaction_stress(*stress_args, self.stress_settings[0])
        groups = self.stress_group[u_code]
        present = np.unique(groups) if (groups != groups[0]).any() else groups[:1]
        if present.size == 1:
            return loading.compaction_stress(*stress_args, self.stress_settings[present[0]])
        entry_group = groups[inverse].reshape(np.shape(stress_args[1]))
        sigma = None
        for g in present:
            part = loading.compaction_stress(*stress_args, self.stress_settings[g])
            if sigma is None:
                sigma = part
            else:
                np.copyto(sigma, part, where=entry_group == g)
        return sigma

    def column_codes(self, cell_x: NDArray, cell_y: NDArray, resolution_m: float) -> NDArray:
        """Return the code index of columns, from the map at their centres (``dtype``)."""
        x_m, y_m = (cell_x + 0.5) * resolution_m, (cell_y + 0.5) * resolution_m
        return self._lut[self.terrain_map.code_at(x_m, y_m)]

    def tile_codes(
        self, tile_x: int, tile_y: int, tile_cells: int, resolution_m: float
    ) -> NDArray:
        """Return the code index of a tile's columns, in the grid's cell order (y-major)."""
        local = np.arange(tile_cells * tile_cells)
        cx = tile_x * tile_cells + local % tile_cells
        cy = tile_y * tile_cells + local // tile_cells
        return self.column_codes(cx, cy, resolution_m)

    def element_law(self, index: NDArray) -> physics.CompactionLaw:
        """Return the compaction law of elements of code indices ``index``, fields as arrays."""
        arrays = {k: v.take(index) for k, v in self._law_fields.items()}
        return physics.CompactionLaw(**self._law_kwargs, **arrays)

    def step_soils(
        self, u_code: NDArray, inverse: NDArray, surface: tuple, centre: tuple
    ) -> tuple[physics.CompactionLaw, ShearSoil, NDArray | None]:
        """
        Return the compaction law of each element and the shear soil of each patch.

        Parameters
        ----------
        u_code : numpy.ndarray
            Code index of each distinct element of the step [-].
        inverse : numpy.ndarray
            For every (wheel, entry), its position among the distinct elements [-].
        surface : tuple
            The first arguments of :func:`surface_counts` (stencil entries, patches).
        centre : tuple
            Column indices of the patch centres and the resolution, for
            :meth:`column_codes`.

        Returns
        -------
        tuple
            (law, shear soil, counts): the scalar ones of the code when all elements
            share one (the usual step, as cheap as without a map; counts None), else
            per element and per wheel, with the :func:`surface_counts` they came from.

        """
        first = int(u_code[0]) if u_code.size else 0
        if not u_code.size or (u_code == first).all():
            return self.laws[first], self.shear[first], None
        counts = surface_counts(*surface, inverse, u_code, len(self.codes))
        return self.element_law(u_code), self.patch_soil(counts, centre), counts

    def patch_soil(self, counts: NDArray, centre: tuple) -> ShearSoil:
        """
        Average the shear soil under each patch, weighted by area.

        Parameters
        ----------
        counts : numpy.ndarray
            Surface cells of each code index inside each patch, (wheels, codes)
            (:func:`surface_counts`) [-].
        centre : tuple
            Column indices of the patch centres and the resolution: the code there is
            used for a patch without a cell inside.

        Returns
        -------
        ShearSoil
            One value per wheel of each field.

        """
        total = counts.sum(axis=1)
        empty = total == 0.0
        if empty.any():
            counts = counts.copy()
            counts[empty, self.column_codes(*centre)[empty]] = 1.0
            total = counts.sum(axis=1)
        values = (counts @ self._shear) / total[:, None]
        return ShearSoil(*values.T)


def code_parameter_spec(name: str) -> ParamSpec | None:
    """
    Return the schema entry of a per-code parameter name, None for another name.

    ``terrain.codes.<name>.saturation_pct`` takes the type and range of
    ``soil.saturation_pct``; whether ``<name>`` is a code of the map is not checked.
    """
    if not name.startswith(CODE_PARAMETER_PREFIX):
        return None
    key = name.rpartition('.')[2]
    if key not in _CODE_KEYS or name.count('.') != 3:
        return None
    return replace(_SOIL_SPECS[f'soil.{key}'], name=name, structural=False)


def code_parameter_specs(codes: SoilCodes) -> list[ParamSpec]:
    """
    Build the per-code parameters of a map, with each code's current value as default.

    Returns
    -------
    list of ParamSpec
        ``terrain.codes.<name>.<key>`` for every code of the table and run-time key,
        ranged like ``soil.<key>``, the description naming the code.

    """
    specs = []
    for index, code in enumerate(codes.codes[1:], start=1):
        entry = codes.terrain_map.codes[int(code)]
        for key in _CODE_KEYS:
            base = _SOIL_SPECS[f'soil.{key}']
            specs.append(replace(
                base,
                name=f'{CODE_PARAMETER_PREFIX}{entry.name}.{key}',
                default=codes.params[index][base.name],
                description=f'Terrain code {int(code)} ({entry.name}): {base.description}; '
                'a change applies from then on, the density reached stays',
                structural=False,
            ))
    return specs


def split_code_changes(
    changes: Mapping[str, Any], terrain_map: TerrainMap | None
) -> tuple[dict[str, Any], dict[int, dict[str, Any]]]:
    """
    Split parameter changes into schema ones and per-code soil changes.

    Parameters
    ----------
    changes : Mapping
        ``name -> value``; ``terrain.codes.<name>.saturation_pct`` among them.
    terrain_map : TerrainMap or None
        The model's map (None: no ``soil.map_file``).

    Returns
    -------
    tuple
        (the other changes, ``code -> {soil.<key>: value}``).

    Raises
    ------
    ParamError
        One line: a code name not in the map, a key that cannot change, a value of the
        wrong type or out of range, or a code parameter without a map.

    """
    rest: dict[str, Any] = {}
    codes: dict[int, dict[str, Any]] = {}
    for name, value in changes.items():
        if not name.startswith(CODE_PARAMETER_PREFIX):
            rest[name] = value
            continue
        spec = code_parameter_spec(name)
        if spec is None:
            raise ParamError(
                f'{name}: a terrain code parameter is {CODE_PARAMETER_PREFIX}<name>.'
                f'{"|".join(_CODE_KEYS)}'
            )
        if terrain_map is None:
            raise ParamError(f'{name}: there are no terrain codes without soil.map_file')
        code_name, key = name[len(CODE_PARAMETER_PREFIX):].split('.')
        try:
            code = terrain_map.code_named(code_name)
        except TerrainMapError as err:
            raise ParamError(f'{name}: {err}') from err
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f'{name}: {value!r} has the wrong type, expected double')
        if not spec.min_value <= value <= spec.max_value:
            raise ParamError(
                f'{name}: {value!r} is out of range [{spec.min_value:g}, {spec.max_value:g}]'
            )
        codes.setdefault(code, {})[f'soil.{key}'] = float(value)
    return rest, codes


def load_soil_codes(path: str | Path, params: TerrainParams) -> SoilCodes:
    """
    Load a terrain-code map and build its soils on ``params``.

    Raises
    ------
    TerrainMapError
        With one line naming the file, code or key (see :func:`load_terrain_map`).

    """
    return SoilCodes(load_terrain_map(Path(path).expanduser()), params)
