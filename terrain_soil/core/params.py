"""
The one parameter schema of terrain_soil.

Every vehicle, soil, grid, model and node parameter is declared here once: its
name (with the unit as suffix), type, default, description (with the unit) and
range. From this table come the ROS parameter declarations of the node, the
YAML loader of the tools, validation, and the README parameter table
(``python -m terrain_soil.core.params --markdown``).

Values a user sees are in the units their names carry (kPa, deg, g/cm^3, %);
:class:`TerrainParams` converts them once to SI for the model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from pathlib import Path
import sys
from typing import Any

from terrain_soil.physics.constants import STANDARD_GRAVITY_M_S2
import yaml

__all__ = [
    'KG_M3_PER_G_CM3',
    'NODE_NAME',
    'PA_PER_KPA',
    'SCHEMA',
    'ParamError',
    'ParamSpec',
    'params_yaml',
    'TerrainParams',
    'default_values',
    'load_yaml',
    'markdown_table',
    'validate',
    'yaml_overrides',
]

NODE_NAME = 'terrain_soil'
#: Pa per kPa: a schema ``*_kpa`` stress times this is the model's SI stress [Pa].
PA_PER_KPA = 1e3
#: kg/m^3 per g/cm^3: a schema ``*_g_cm3`` density times this is the SI density [kg/m^3].
KG_M3_PER_G_CM3 = 1e3


class ParamError(ValueError):
    """A parameter value or file that terrain_soil cannot use; the message says what to change."""


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter of the schema.

    Attributes
    ----------
    name : str
        Dotted ROS parameter name, with the unit as suffix.
    value_type : str
        One of ``double``, ``integer``, ``bool``, ``string``, ``double_array``,
        ``string_array``.
    default : Any
        Default value.
    description : str
        What it is, with its unit; source or calibration where it is not from the paper.
    min_value, max_value : float, optional
        Inclusive range (for arrays: of every element).
    structural : bool
        True where a change needs a new soil grid or wheel set; such parameters
        are read-only at run time.

    """

    name: str
    value_type: str
    default: Any
    description: str
    min_value: float | None = None
    max_value: float | None = None
    structural: bool = False


_STRYKER_WHEELS = [f'wheel_{axle}{side}' for axle in range(1, 5) for side in 'lr']
# Axle stations of the Stryker ICV measured from the centre of the wheelbase: axle
# spacings 1.2 / 1.5 / 1.2 m (estimated from published side-view drawings; 3.9 m from
# first to last axle), track width 2.3 m.
_AXLE_X_M = [1.95, 0.75, -0.75, -1.95]
_TRACK_M = 2.3

# fmt: off
SCHEMA: tuple[ParamSpec, ...] = (
    # --- node ---------------------------------------------------------------
    ParamSpec('update_rate_hz', 'double', 100.0,
              'Rate of the model step and of the all-wheel outputs [Hz]', 1.0, 2000.0),
    ParamSpec('wrench_rate_hz', 'double', 100.0,
              'Rate of the per-wheel WrenchStamped outputs, at most update_rate_hz [Hz]',
              0.1, 2000.0),
    ParamSpec('map_rate_hz', 'double', 1.0,
              'Rate of the soil-map PointCloud2 [Hz]', 0.01, 20.0),
    ParamSpec('map_radius_m', 'double', 6.0,
              'Radius around the vehicle covered by the soil map [m]', 0.5, 50.0),
    ParamSpec('stale_input_timeout_s', 'double', 0.5,
              'Inputs older than this give zero forces and a diagnostics warning [s]',
              0.001, 60.0),
    ParamSpec('max_plausible_speed_m_s', 'double', 40.0,
              'Odometry speeds above this are rejected as absurd [m/s]', 0.1, 1000.0),
    ParamSpec('max_plausible_spin_rad_s', 'double', 200.0,
              'Wheel spin rates above this (either way) are rejected as absurd: 200 rad/s is '
              '100 m/s at the Stryker rim, 20 m/s on a 0.1 m robot wheel [rad/s]', 1.0, 10000.0),
    ParamSpec('max_plausible_yaw_rate_rad_s', 'double', 10.0,
              'Odometry yaw rates above this (either way) are rejected as absurd; 10 rad/s is '
              'a skid-steer robot spinning on the spot [rad/s]', 0.1, 1000.0),
    ParamSpec('soil_state_file', 'string', '~/.ros/terrain_soil_state.npz',
              "Soil state file written by ~/save_soil and read by ~/load_soil; '~' is "
              'expanded [path]'),
    # --- vehicle (Table 1) --------------------------------------------------
    ParamSpec('vehicle.weight_kn', 'double', 169.0,
              'Vehicle weight, shared equally by the wheels (Table 1) [kN]', 0.01, 10000.0),
    ParamSpec('vehicle.max_speed_m_s', 'double', 27.0,
              'Top speed of the vehicle, caps the reported turning speed (paper 4.1) [m/s]',
              0.1, 200.0),
    ParamSpec('vehicle.tire_diameter_m', 'double', 1.118,
              'Tire diameter (Table 1) [m]', 0.05, 5.0),
    ParamSpec('vehicle.tire_width_m', 'double', 0.279,
              'Tire section width (Table 1) [m]', 0.01, 3.0),
    ParamSpec('vehicle.tire_section_height_m', 'double', 0.552,
              'Tire section height (Table 1) [m]', 0.01, 3.0),
    ParamSpec('vehicle.tire_deflection_m', 'double', 0.04,
              'Tire deflection on soil, sets the contact length and pressure (not in the paper; '
              'calibrated to its Fig. 5-8 results, see docs/paper_reproduction.md: 7 % of the '
              'section height, in the plausible 0.03-0.12 m) [m]', 0.0, 1.0),
    ParamSpec('vehicle.wheel_names', 'string_array', list(_STRYKER_WHEELS),
              'Wheel names, axle 1 at the front, l/r side [-]', structural=True),
    ParamSpec('vehicle.spin_joint_names', 'string_array',
              [f'{w}_joint' for w in _STRYKER_WHEELS],
              'JointState names of the wheel spin joints, in wheel_names order [-]',
              structural=True),
    ParamSpec('vehicle.steer_joint_names', 'string_array', [''] * 8,
              "JointState names of steering joints, '' where a wheel does not steer [-]",
              structural=True),
    ParamSpec('vehicle.wheel_x_m', 'double_array',
              [x for x in _AXLE_X_M for _ in 'lr'],
              'Wheel positions forward of the base frame (estimated Stryker axle '
              'stations) [m]', -100.0, 100.0, structural=True),
    ParamSpec('vehicle.wheel_y_m', 'double_array',
              [s * _TRACK_M / 2.0 for _ in _AXLE_X_M for s in (1.0, -1.0)],
              'Wheel positions left of the base frame (track 2.3 m) [m]', -100.0, 100.0,
              structural=True),
    # --- soil (Table 2 and calibrated) -------------------------------------
    ParamSpec('soil.rci_kpa', 'double', 552.0,
              'Rating cone index, used only by the semi-empirical comparison (Table 2) [kPa]',
              1.0, 100000.0),
    ParamSpec('soil.bulk_density_g_cm3', 'double', 1.25,
              'Initial bulk density of the undisturbed soil (Table 2) [g/cm^3]', 0.3, 2.6,
              structural=True),
    ParamSpec('soil.saturation_pct', 'double', 50.0,
              'Degree of saturation of the soil, S_1 of Eq. 3 (Table 2) [%]', 0.0, 100.0),
    ParamSpec('soil.cohesion_kpa', 'double', 27.4,
              'Cohesion c (Table 2) [kPa]', 0.0, 1000.0),
    ParamSpec('soil.friction_angle_deg', 'double', 17.0,
              'Angle of internal friction phi (Table 2) [deg]', 0.0, 60.0),
    ParamSpec('soil.shear_modulus_m', 'double', 0.10,
              'Shear deformation modulus K (Table 2) [m]', 1e-4, 10.0),
    ParamSpec('soil.rebound_g_cm3', 'double', 0.02,
              'Rebound constant (Table 2) [g/cm^3]', 0.0, 0.5),
    ParamSpec('soil.time_constant_s', 'double', 0.2,
              'Deformation time constant tau (paper 4.1) [s]', 1e-4, 100.0),
    ParamSpec('soil.compression_index_g_cm3', 'double', 0.40,
              'Compression index C, density gained per decade of stress (not in the paper; '
              'calibrated to its Fig. 5-8 results, see docs/paper_reproduction.md: the upper end '
              'of the 0.1-0.4 range of Larson et al. 1980 for fine-grained soils) [g/cm^3]',
              0.001, 2.0),
    ParamSpec('soil.preconsolidation_stress_kpa', 'double', 75.0,
              'Largest stress the undisturbed soil has carried, sigma_k of Eq. 3: the virgin '
              'curve passes through (this stress, bulk density + rebound) at the reference '
              'saturation (not in the paper; calibrated to its Fig. 5-8 results, see '
              'docs/paper_reproduction.md) [kPa]', 0.1, 10000.0),
    ParamSpec('soil.reference_saturation_pct', 'double', 50.0,
              'Saturation S_k at which the virgin curve was measured (Eq. 3) [%]', 0.0, 100.0),
    ParamSpec('soil.saturation_slope_g_cm3', 'double', 0.25,
              'S_T of Eq. 3, density change per unit degree of saturation at a given stress '
              '(not in the paper; calibrated to its Fig. 8 result, see '
              'docs/paper_reproduction.md) [g/cm^3]', -5.0, 5.0),
    ParamSpec('soil.concentration_factor', 'double', 3.0,
              'Froehlich concentration factor of Eq. 1; 3 is Boussinesq, 4-6 softer soils. '
              '3 uses the exact rectangle solution on the grid, other values integrate Eq. 1 over '
              'the patch numerically [-]', 2.0, 8.0),
    # --- grid ---------------------------------------------------------------
    ParamSpec('grid.resolution_m', 'double', 0.05,
              'Horizontal size of a soil column [m]', 0.005, 1.0, structural=True),
    ParamSpec('grid.tile_cells', 'integer', 32,
              'Columns along each side of a lazily allocated tile, a power of two [-]', 4, 1024,
              structural=True),
    ParamSpec('grid.layer_bottoms_m', 'double_array',
              [0.025, 0.075, 0.125, 0.2, 0.3, 0.4, 0.5],
              'Depths of the bottoms of the soil layers, increasing, the last >= 0.5 [m]',
              0.001, 10.0, structural=True),
    ParamSpec('grid.reach_depth_ratio', 'double', 0.5,
              'Stress is evaluated this many layer depths beyond the contact patch; 0.5 keeps '
              'sinkage within 0.7 % and compaction energy within 1 % of 2.0 (measured, see '
              'README) [-]', 0.1, 10.0, structural=True),
    ParamSpec('grid.coarsen_depth_ratio', 'double', 0.75,
              'Deep layers use cells 2^k columns wide, the largest within this times the '
              'layer depth (stress at depth z varies over lengths of order z); 0 keeps every '
              'layer at grid.resolution_m. 0.75 changes sinkage by 0.5 % and compaction '
              'energy by 0.1 % against 0, with 40 % of the elements (measured) [-]',
              0.0, 10.0, structural=True),
    # --- model --------------------------------------------------------------
    ParamSpec('model.min_speed_m_s', 'double', 0.05,
              'Below this wheel speed no compaction resistance force is applied (its power '
              'is still counted) [m/s]', 1e-4, 10.0),
    ParamSpec('model.cerruti', 'bool', True,
              'Add the Cerruti stresses of the horizontal tire loads (Eq. 2) [-]'),
)
# fmt: on

_YAML_HEADER = """\
terrain_soil parameters: the Stryker 8x8 ICV (paper Table 1) on USCS CL soil of the
Ethan Allen Firing Range terrain code (paper Table 2). A ROS 2 parameters file:
  terrain_soil_node --ros-args --params-file config/stryker_cl.yaml
Values not in the paper carry their source or calibration in their comment.
Generated from the schema: python -m terrain_soil.core.params --yaml > config/stryker_cl.yaml"""

_BY_NAME = {spec.name: spec for spec in SCHEMA}


def default_values() -> dict[str, Any]:
    """Every parameter at its default, as a flat ``name -> value`` mapping."""
    return {spec.name: _copy(spec.default) for spec in SCHEMA}


def _copy(value: Any) -> Any:
    return list(value) if isinstance(value, list) else value


def _coerce(spec: ParamSpec, value: Any) -> Any:
    """Check the type of one value and return it in its canonical Python type."""
    kind = spec.value_type
    if kind == 'double':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f'{spec.name}: expected a number, got {value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise ParamError(f'{spec.name}: must be finite, got {value!r}')
        return value
    if kind == 'integer':
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamError(f'{spec.name}: expected an integer, got {value!r}')
        return int(value)
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ParamError(f'{spec.name}: expected true or false, got {value!r}')
        return value
    if kind == 'string':
        if not isinstance(value, str):
            raise ParamError(f'{spec.name}: expected a string, got {value!r}')
        return value
    if kind in ('double_array', 'string_array'):
        if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
            raise ParamError(f'{spec.name}: expected a list, got {value!r}')
        items = list(value)
        if kind == 'string_array':
            if not all(isinstance(v, str) for v in items):
                raise ParamError(f'{spec.name}: expected a list of strings, got {items!r}')
            return items
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            raise ParamError(f'{spec.name}: expected a list of numbers, got {items!r}')
        items = [float(v) for v in items]
        if not all(math.isfinite(v) for v in items):
            raise ParamError(f'{spec.name}: every element must be finite, got {items!r}')
        return items
    raise AssertionError(f'unknown schema type {kind}')


def _check_range(spec: ParamSpec, value: Any) -> None:
    values = value if isinstance(value, list) else [value]
    for v in values:
        if not isinstance(v, (int, float)) or isinstance(v, bool):
            return
        if spec.min_value is not None and v < spec.min_value:
            raise ParamError(
                f'{spec.name} = {v!r} is below its minimum {spec.min_value!r}; '
                f'use a value in [{spec.min_value}, {spec.max_value}]'
            )
        if spec.max_value is not None and v > spec.max_value:
            raise ParamError(
                f'{spec.name} = {v!r} is above its maximum {spec.max_value!r}; '
                f'use a value in [{spec.min_value}, {spec.max_value}]'
            )


def _check_consistency(values: Mapping[str, Any]) -> None:
    """Run the checks that involve more than one parameter (and the non-empty state file path)."""
    if not str(values['soil_state_file']).strip():
        raise ParamError('soil_state_file must be a non-empty path')
    names = values['vehicle.wheel_names']
    if not names:
        raise ParamError('vehicle.wheel_names is empty; list at least one wheel')
    if len(set(names)) != len(names):
        raise ParamError(f'vehicle.wheel_names has duplicates: {names}')
    for key in (
        'vehicle.spin_joint_names',
        'vehicle.steer_joint_names',
        'vehicle.wheel_x_m',
        'vehicle.wheel_y_m',
    ):
        if len(values[key]) != len(names):
            raise ParamError(
                f'{key} has {len(values[key])} entries but vehicle.wheel_names has '
                f'{len(names)}; give one per wheel'
            )
    radius = values['vehicle.tire_diameter_m'] / 2.0
    if values['vehicle.tire_deflection_m'] >= min(values['vehicle.tire_section_height_m'], radius):
        raise ParamError(
            'vehicle.tire_deflection_m must be smaller than the tire section height and radius'
        )
    tile = values['grid.tile_cells']
    if tile & (tile - 1):
        raise ParamError(f'grid.tile_cells must be a power of two (16, 32, 64, ...), got {tile}')
    bottoms = values['grid.layer_bottoms_m']
    if any(b1 <= b0 for b0, b1 in zip(bottoms, bottoms[1:])) or not bottoms:
        raise ParamError(f'grid.layer_bottoms_m must increase strictly, got {bottoms}')
    if bottoms[-1] < 0.5:
        raise ParamError(f'grid.layer_bottoms_m must reach at least 0.5 m, got {bottoms[-1]}')
    # Below the largest earlier stress the rebound branch must lie above the virgin
    # curve, or reloading would compact: C / ln(10) > rebound.
    if values['soil.compression_index_g_cm3'] <= values['soil.rebound_g_cm3'] * math.log(10.0):
        raise ParamError(
            'soil.compression_index_g_cm3 must exceed 2.303 x soil.rebound_g_cm3, or reloading '
            'below the earlier maximum stress would compact the soil; raise C or lower the rebound'
        )
    if values['wrench_rate_hz'] > values['update_rate_hz']:
        raise ParamError(
            f'wrench_rate_hz ({values["wrench_rate_hz"]}) exceeds update_rate_hz '
            f'({values["update_rate_hz"]}); lower it or raise the update rate'
        )


def validate(
    values: Mapping[str, Any], *, base: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """
    Check a set of parameter values against the schema and return a complete mapping.

    Parameters
    ----------
    values : Mapping
        Flat ``name -> value`` mapping; names missing from it keep ``base``.
    base : Mapping, optional
        Values to start from; the schema defaults when omitted.

    Returns
    -------
    dict
        Every schema parameter, checked and coerced.

    Raises
    ------
    ParamError
        On an unknown name, a wrong type, a value out of range or an
        inconsistent combination; the message names the parameter and the fix.

    """
    merged = dict(default_values() if base is None else base)
    for name, value in values.items():
        spec = _BY_NAME.get(name)
        if spec is None:
            raise ParamError(
                f'unknown parameter {name!r}; the known ones are listed by '
                '`python -m terrain_soil.core.params --markdown`'
            )
        value = _coerce(spec, value)
        _check_range(spec, value)
        merged[name] = value
    _check_consistency(merged)
    return merged


def _flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def yaml_overrides(path: str | Path, *, node_name: str = NODE_NAME) -> dict[str, Any]:
    """Return the schema values a parameters file sets (unvalidated; see :func:`load_yaml`)."""
    return _read_yaml(Path(path), node_name)


def load_yaml(path: str | Path, *, node_name: str = NODE_NAME) -> dict[str, Any]:
    """
    Read a ROS 2 parameters file (``<node>: ros__parameters: ...``) or a plain mapping.

    Parameters
    ----------
    path : str or Path
        YAML file.
    node_name : str, default "terrain_soil"
        Node section to read; ``/**`` sections are read too.

    Returns
    -------
    dict
        Validated complete parameter mapping.

    Raises
    ------
    ParamError
        When the file is missing, not YAML, or holds an invalid parameter.

    """
    path = Path(path)
    flat = _read_yaml(path, node_name)
    try:
        return validate(flat)
    except ParamError as err:
        raise ParamError(f'{path}: {err}') from err


def _read_yaml(path: Path, node_name: str) -> dict[str, Any]:
    try:
        tree = yaml.safe_load(path.read_text(encoding='utf-8'))
    except FileNotFoundError as err:
        raise ParamError(f'parameter file {path} does not exist') from err
    except UnicodeDecodeError as err:
        raise ParamError(
            f'parameter file {path} is not UTF-8 text (byte {err.start}); save it as UTF-8'
        ) from err
    except (OSError, yaml.YAMLError) as err:
        reason = ' '.join(str(err).split())  # YAML errors span lines; keep one
        raise ParamError(f'parameter file {path} is not readable YAML: {reason}') from err
    if tree is None:
        tree = {}
    if not isinstance(tree, Mapping):
        raise ParamError(f'parameter file {path} must hold a mapping')
    sections = [
        tree[k]['ros__parameters']
        for k in ('/**', node_name, '/' + node_name)
        if isinstance(tree.get(k), Mapping) and 'ros__parameters' in tree[k]
    ]
    if not sections and any(
        isinstance(v, Mapping) and 'ros__parameters' in v for v in tree.values()
    ):
        raise ParamError(f'parameter file {path} has no section for node {node_name!r}')
    flat: dict[str, Any] = {}
    for section in sections or [tree]:
        flat.update(_flatten(section))
    # Parameters the node does not own (use_sim_time, qos overrides) belong to rclpy.
    return {k: v for k, v in flat.items() if k in _BY_NAME or not is_ros_builtin(k)}


def is_ros_builtin(name: str) -> bool:
    """Parameters that rclpy owns, not terrain_soil (``use_sim_time``, ``qos_overrides.*``)."""
    return name in ('use_sim_time', 'start_type_description_service') or name.startswith(
        'qos_overrides'
    )


@dataclass(frozen=True)
class TerrainParams:
    """
    The model's parameters in SI units (kg, m, s, Pa, rad), built from a schema mapping.

    Attributes are named after the schema with SI units; see :data:`SCHEMA`.
    """

    values: Mapping[str, Any]

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None = None) -> TerrainParams:
        """Validate a (partial) flat mapping of schema values and wrap it."""
        return cls(validate(values or {}))

    @classmethod
    def from_yaml(cls, path: str | Path) -> TerrainParams:
        """Read and validate a ROS parameters file."""
        return cls(load_yaml(path))

    def replace(self, changes: Mapping[str, Any]) -> TerrainParams:
        """Return a copy with some schema values changed (validated)."""
        return TerrainParams(validate(changes, base=self.values))

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    # SI views: the one place where the units of the schema are converted.
    @property
    def wheel_names(self) -> list[str]:
        """Wheel names, axle 1 first."""
        return list(self.values['vehicle.wheel_names'])

    @property
    def vehicle_weight_n(self) -> float:
        """Vehicle weight [N]."""
        return self.values['vehicle.weight_kn'] * 1e3

    @property
    def wheel_load_n(self) -> float:
        """Return the normal load of each wheel, an equal share of the weight [N]."""
        return self.vehicle_weight_n / len(self.wheel_names)

    @property
    def tire_radius_m(self) -> float:
        """Undeflected tire radius [m]."""
        return self.values['vehicle.tire_diameter_m'] / 2.0

    @property
    def rating_cone_index_pa(self) -> float:
        """Rating cone index RCI [Pa]."""
        return self.values['soil.rci_kpa'] * PA_PER_KPA

    @property
    def cohesion_pa(self) -> float:
        """Cohesion c [Pa]."""
        return self.values['soil.cohesion_kpa'] * PA_PER_KPA

    @property
    def friction_angle_rad(self) -> float:
        """Angle of internal friction phi [rad]."""
        return math.radians(self.values['soil.friction_angle_deg'])

    @property
    def bulk_density_kg_m3(self) -> float:
        """Bulk density of the undisturbed soil [kg/m^3]."""
        return self.values['soil.bulk_density_g_cm3'] * KG_M3_PER_G_CM3

    @property
    def unit_weight_n_per_m3(self) -> float:
        """Return the unit weight of the undisturbed soil, gamma = rho g [N/m^3]."""
        return self.bulk_density_kg_m3 * STANDARD_GRAVITY_M_S2

    @property
    def rebound_kg_m3(self) -> float:
        """Rebound constant R_b of the compaction law [kg/m^3]."""
        return self.values['soil.rebound_g_cm3'] * KG_M3_PER_G_CM3

    @property
    def compression_index_kg_m3(self) -> float:
        """Compression index C of Eq. 3, density per decade of stress [kg/m^3]."""
        return self.values['soil.compression_index_g_cm3'] * KG_M3_PER_G_CM3

    @property
    def preconsolidation_stress_pa(self) -> float:
        """Largest stress the undisturbed soil has carried, sigma_k of Eq. 3 [Pa]."""
        return self.values['soil.preconsolidation_stress_kpa'] * PA_PER_KPA

    @property
    def saturation(self) -> float:
        """Degree of saturation S_1 of Eq. 3, a fraction [-]."""
        return self.values['soil.saturation_pct'] / 100.0

    @property
    def reference_saturation(self) -> float:
        """Saturation S_k at which the virgin curve was measured (Eq. 3), a fraction [-]."""
        return self.values['soil.reference_saturation_pct'] / 100.0

    @property
    def saturation_slope_kg_m3(self) -> float:
        """S_T of Eq. 3, density change per unit degree of saturation [kg/m^3]."""
        return self.values['soil.saturation_slope_g_cm3'] * KG_M3_PER_G_CM3


def markdown_table() -> str:
    """Render the schema as a markdown table, for the README."""
    lines = ['| parameter | type | default | range | description |', '|---|---|---|---|---|']
    for s in SCHEMA:
        rng = '' if s.min_value is None else f'[{s.min_value:g}, {s.max_value:g}]'
        default = (
            s.default
            if not isinstance(s.default, list)
            else (
                '['
                + ', '.join(f'{v:g}' if isinstance(v, float) else repr(v) for v in s.default)
                + ']'
            )
        )
        flag = ' (read-only)' if s.structural else ''
        row = f'| `{s.name}` | {s.value_type} | {default} | {rng} | {s.description}{flag} |'
        lines.append(row)
    return '\n'.join(lines)


def _yaml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return f'"{value}"'
    return '[' + ', '.join(_yaml_scalar(v) for v in value) + ']'


def params_yaml(values: Mapping[str, Any] | None = None, *, header: str = '') -> str:
    """
    Render a ROS 2 parameters file for the node, with every schema description as a comment.

    Parameters
    ----------
    values : Mapping, optional
        Values to write; the schema defaults when omitted.
    header : str, default ""
        Comment lines to put first.

    Returns
    -------
    str
        YAML text (floats written as ``1.0``, so rclpy keeps their type).

    """
    values = default_values() if values is None else values
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    lines += [f'{NODE_NAME}:', '  ros__parameters:']
    group = None
    for spec in SCHEMA:
        prefix, _, key = spec.name.rpartition('.')
        if prefix != group and prefix:
            lines.append(f'    {prefix}:')
        group = prefix
        indent = '      ' if prefix else '    '
        lines.append(f'{indent}# {spec.description}')
        lines.append(f'{indent}{key}: {_yaml_scalar(values[spec.name])}')
    return '\n'.join(lines) + '\n'


def main(argv: list[str] | None = None) -> int:
    """Print the schema as markdown (``--markdown``) or check a YAML file."""
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == '--markdown':
        print(markdown_table())
        return 0
    if argv and argv[0] == '--yaml':
        print(params_yaml(header=_YAML_HEADER), end='')
        return 0
    if len(argv) == 1:
        try:
            load_yaml(argv[0])
        except ParamError as err:
            print(f'error: {err}', file=sys.stderr)
            return 2
        print(f'{argv[0]}: ok')
        return 0
    print(
        'usage: python -m terrain_soil.core.params (--markdown | --yaml | FILE.yaml)',
        file=sys.stderr,
    )
    return 2


if __name__ == '__main__':
    sys.exit(main())
