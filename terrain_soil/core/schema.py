"""
The table of every terrain_soil parameter: name (unit as suffix), type, default, range.

:mod:`terrain_soil.core.params` validates, loads and converts values by this
table; it is kept apart so that the table reads as one list.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ['KG_M3_PER_G_CM3', 'NODE_NAME', 'PA_PER_KPA', 'SCHEMA', 'ParamSpec']

NODE_NAME = 'terrain_soil'
#: Pa per kPa: a schema ``*_kpa`` stress times this is the model's SI stress [Pa].
PA_PER_KPA = 1e3
#: kg/m^3 per g/cm^3: a schema ``*_g_cm3`` density times this is the SI density [kg/m^3].
KG_M3_PER_G_CM3 = 1e3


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
    choices : tuple of str
        For a string parameter, the values it may take (empty: any string).

    """

    name: str
    value_type: str
    default: Any
    description: str
    min_value: float | None = None
    max_value: float | None = None
    structural: bool = False
    choices: tuple[str, ...] = ()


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
    ParamSpec('max_world_coordinate_m', 'double', 1e7,
              'Odometry and pose positions with x or y beyond this (either way) are rejected '
              'as outside the world; 1e7 m admits UTM coordinates (northings reach 1e7 m) [m]',
              100.0, 1e9),
    ParamSpec('assume_rolling', 'bool', False,
              'No joint states needed: each wheel spins as it would rolling without slip at '
              "its centre's longitudinal speed from the odometry twist (yaw rate included) "
              'over the rolling radius, so longitudinal slip and its shear are zero by '
              'assumption, not measured; spin rates of joint states are ignored, their steer '
              'angles used [-]'),
    ParamSpec('loop_thread', 'bool', False,
              'Tick on a thread of its own on a steady clock (terrain_soil/ros/loop_thread.py) '
              "instead of the executor's timer, on wall time only. It costs the loop less "
              'and reaches a higher rate at 1 kHz with one vehicle, but its steps share the GIL '
              "with the executor's callbacks: with a fleet's many inputs it is slower (README, "
              'Speed), so off by default [-]',
              structural=True),
    ParamSpec('soil_state_file', 'string', '~/.ros/terrain_soil_state.npz',
              "Soil state file written by ~/save_soil and read by ~/load_soil; '~' is "
              'expanded [path]'),
    # --- vehicles (a fleet on one soil, docs/fleet.md) --------------------------
    ParamSpec('vehicles.names', 'string_array', [''],
              'Names of several vehicles on one soil: inputs /<name>/joint_states and '
              "/<name>/odom, outputs under /terrain_soil/<name>/; [''] is one unnamed vehicle "
              'on the topics of msg_config/topics.yaml [-]', structural=True),
    ParamSpec('vehicles.params_files', 'string_array', [''],
              'Parameters file of each vehicle in vehicles.names order, whose vehicle.* section '
              "makes it (config/stryker_cl.yaml serves); '' is this node's own vehicle.* "
              "values; one entry serves every vehicle; '~' is expanded [path]",
              structural=True),
    # --- vehicle (Table 1) --------------------------------------------------
    ParamSpec('vehicle.urdf_file', 'string', '',
              'URDF of the vehicle (README, "Vehicle from a URDF"): its wheels, joints, tire '
              'size and mass replace the defaults, values set in the parameters file replace '
              "the URDF's; '' is off; '~' is expanded [path]", structural=True),
    ParamSpec('vehicle.use_robot_description', 'bool', False,
              'Take the URDF from the /robot_description topic (std_msgs/String, transient '
              'local, as robot_state_publisher offers it) when vehicle.urdf_file is empty [-]',
              structural=True),
    ParamSpec('vehicle.base_frame', 'string', '',
              "URDF link whose frame the wheel positions are given in (the odometry's child "
              "frame); '' is the URDF's root link [-]", structural=True),
    ParamSpec('vehicle.weight_kn', 'double', 169.0,
              'Vehicle weight (Table 1), shared by the wheels as equal springs under a rigid '
              'plane through the CG (vehicle.cg_x_m, cg_y_m; README, "Wheel loads") [kN]',
              0.01, 10000.0),
    ParamSpec('vehicle.cg_x_m', 'double', 0.0,
              'Centre of gravity forward of the base frame; sets the static wheel loads. '
              "A URDF's inertials give it; 0 with the wheels centred on the base frame (the "
              "Stryker's axle stations) is the paper's equal loads [m]", -100.0, 100.0),
    ParamSpec('vehicle.cg_y_m', 'double', 0.0,
              'Centre of gravity left of the base frame, as vehicle.cg_x_m [m]', -100.0, 100.0),
    ParamSpec('vehicle.cg_height_m', 'double', 0.0,
              'Height of the centre of gravity above the ground: the load transfer of the '
              "odometry's longitudinal and lateral accelerations, W a h / g; 0 is no transfer "
              "(the paper's loads); a URDF's inertials give it [m]", 0.0, 20.0),
    ParamSpec('vehicle.accel_filter_s', 'double', 0.1,
              'Time constant of the first-order low-pass on the body accelerations taken '
              'from the odometry twist for the load transfer, so that odometry noise does not '
              'jump the loads; 0 is unfiltered [s]', 0.0, 10.0),
    ParamSpec('vehicle.max_speed_m_s', 'double', 27.0,
              'Top speed of the vehicle, caps the reported turning speed (paper 4.1) [m/s]',
              0.1, 200.0),
    ParamSpec('vehicle.tire_diameter_m', 'double', 1.118,
              'Tire diameter (Table 1) [m]', 0.05, 5.0),
    ParamSpec('vehicle.tire_width_m', 'double', 0.279,
              'Tire section width (Table 1) [m]', 0.01, 3.0),
    ParamSpec('vehicle.tire_section_height_m', 'double', 0.552,
              'Tire section height (Table 1) [m]', 0.01, 3.0),
    ParamSpec('vehicle.contact_model', 'string', 'uniform',
              "Contact stress under a tire: 'uniform' (the paper's reading: the load spread "
              "evenly over a flat patch that grows with sinkage) or 'keller2005' (Keller 2005's "
              'footprint and stress profile, as SoilFlex); see README [-]',
              choices=('uniform', 'keller2005')),
    ParamSpec('vehicle.inflation_pressure_kpa', 'double', 207.0,
              'Tire inflation pressure, for the keller2005 footprint (not in the paper; 207 kPa '
              "= 30 psi, the SoilFlex reference case's value) [kPa]", 10.0, 1000.0),
    ParamSpec('vehicle.recommended_inflation_pressure_kpa', 'double', 207.0,
              "Tire maker's recommended inflation at this load, for the keller2005 footprint "
              '(not in the paper; as inflation_pressure_kpa) [kPa]', 10.0, 1000.0),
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
    ParamSpec('vehicle.spin_joint_signs', 'double_array', [1.0],
              'Sign of each spin joint, in wheel_names order, 1.0 or -1.0: -1 where its axis '
              'points right (a mirrored URDF axis 0 -1 0), whose velocity is negative going '
              'forward; the joint-state velocity times the sign is the forward spin. One entry '
              'is the sign of every wheel (ROS parameter files cannot hold an empty list); a '
              'URDF gives one per wheel [-]', -1.0, 1.0, structural=True),
    ParamSpec('vehicle.steer_joint_names', 'string_array',
              [f'wheel_{a}{s}_steer_joint' for a in (1, 2) for s in 'lr'] + [''] * 4,
              "JointState names of steering joints, '' where a wheel does not steer; the "
              'Stryker steers its two front axles (a joint that never comes leaves the wheel '
              'straight) [-]',
              structural=True),
    ParamSpec('vehicle.wheel_x_m', 'double_array',
              [x for x in _AXLE_X_M for _ in 'lr'],
              'Wheel positions forward of the base frame (estimated Stryker axle '
              'stations) [m]', -100.0, 100.0, structural=True),
    ParamSpec('vehicle.wheel_y_m', 'double_array',
              [s * _TRACK_M / 2.0 for _ in _AXLE_X_M for s in (1.0, -1.0)],
              'Wheel positions left of the base frame (track 2.3 m) [m]', -100.0, 100.0,
              structural=True),
    ParamSpec('vehicle.kind', 'string', 'wheeled',
              "'wheeled' (the wheel_* and tire_* parameters) or 'tracked' (the track_* and "
              "sprocket_* parameters: each track is one 'wheel' of the outputs, docs/tracks.md) "
              '[-]', structural=True, choices=('wheeled', 'tracked')),
    ParamSpec('vehicle.track_names', 'string_array', ['track_left', 'track_right'],
              'Track names of a tracked vehicle, the wheel names of its outputs [-]',
              structural=True),
    ParamSpec('vehicle.sprocket_joint_names', 'string_array',
              ['sprocket_left_joint', 'sprocket_right_joint'],
              'JointState names of the drive sprockets, in track_names order; their spin '
              'times vehicle.sprocket_radius_m is the track speed [-]', structural=True),
    ParamSpec('vehicle.sprocket_radius_m', 'double', 0.247,
              'Pitch radius of the drive sprockets (M113: 10 teeth on a 0.152 m track pitch) '
              '[m]', 0.01, 3.0),
    ParamSpec('vehicle.track_contact_length_m', 'double', 2.67,
              'Length of track on the ground (M113) [m]', 0.05, 20.0, structural=True),
    ParamSpec('vehicle.track_width_m', 'double', 0.38,
              'Track (shoe) width (M113) [m]', 0.01, 3.0, structural=True),
    ParamSpec('vehicle.track_y_m', 'double_array', [1.08, -1.08],
              'Track centrelines left of the base frame, in track_names order (M113 tread '
              '2.16 m) [m]', -100.0, 100.0, structural=True),
    ParamSpec('vehicle.road_wheels_per_track', 'integer', 5,
              'Road wheels on the ground per track; the soil is loaded under each [-]',
              1, 20, structural=True),
    ParamSpec('vehicle.track_peak_to_mean_ratio', 'double', 1.0,
              "Peak over mean track pressure (Wong's multi-peak distribution): 1 is a rigid "
              'track (uniform pressure), 2-4 a flexible one; docs/tracks.md [-]', 1.0, 10.0),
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
    ParamSpec('soil.preconsolidation_stress_kpa', 'double', 100.0,
              'Largest stress the undisturbed soil has carried, sigma_k of Eq. 3: the virgin '
              'curve passes through (this stress, bulk density + rebound) at the reference '
              'saturation (not in the paper; calibrated to its Fig. 5-8 results, see '
              'docs/paper_reproduction.md) [kPa]', 0.1, 10000.0),
    ParamSpec('soil.reference_saturation_pct', 'double', 50.0,
              'Saturation S_k at which the virgin curve was measured (Eq. 3) [%]', 0.0, 100.0),
    ParamSpec('soil.saturation_slope_g_cm3', 'double', 0.24,
              'S_T of Eq. 3, density change per unit degree of saturation at a given stress '
              '(not in the paper; calibrated to its Fig. 8 result, see '
              'docs/paper_reproduction.md) [g/cm^3]', -5.0, 5.0),
    ParamSpec('soil.concentration_factor', 'double', 3.0,
              'Froehlich concentration factor of Eq. 1; 3 is Boussinesq, 4-6 softer soils. '
              '3 uses the exact rectangle solution, other values an integration accurate to '
              '1 % (README) [-]', 2.0, 8.0),
    ParamSpec('soil.particle_density_g_cm3', 'double', 2.70,
              'Density of the soil solids rho_s, which with the water content sets the '
              'zero-air-voids limit of compaction (not in the paper; 2.70 is typical of clay '
              'minerals, e.g. Hillel 1998 Table 2.1: 2.6-2.75 for clays) [g/cm^3]', 2.0, 3.5),
    ParamSpec('soil.compaction_stress', 'string', 'vertical',
              "Stress that drives compaction (Eq. 3): 'vertical' sigma_z (the paper) or "
              "'mean' normal stress p of the same loads (SoilFlex, O'Sullivan and Robertson "
              "1996; Soehne's radial stresses; needs concentration_factor > 2) [-]",
              choices=('vertical', 'mean')),
    ParamSpec('soil.map_file', 'string', '',
              'Terrain-code map YAML (docs/maps.md): each column takes the soil of its code, '
              "the soil.* parameters outside the map; '' is one soil everywhere; '~' is "
              'expanded [path]', structural=True),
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
    ParamSpec('grid.resident_radius_m', 'double', 100.0,
              'Tiles farther than this from every wheel are written to grid.spill_dir and '
              'read back exactly when a wheel comes near again, so memory depends on this '
              'radius, not on the distance driven (docs/memory.md); 0 keeps every tile in '
              'memory [m]', 0.0, 1e6, structural=True),
    ParamSpec('grid.spill_dir', 'string', '',
              'Folder of the spilled tiles: a session folder of their own inside it, removed '
              "when the node or evaluator ends; '' is the system's temporary folder; '~' is "
              'expanded [path]', structural=True),
    # --- model --------------------------------------------------------------
    ParamSpec('model.min_speed_m_s', 'double', 0.05,
              'Below this wheel speed no compaction resistance force is applied (its power '
              'is still counted) [m/s]', 1e-4, 10.0),
    ParamSpec('model.depth_from_surface', 'bool', True,
              'Stress at an element is taken at its depth below the current (rutted) surface, '
              'and the bulldozing wedge at the sinkage below the surface ahead; false: below '
              'the original surface (the paper is silent) [-]'),
    ParamSpec('model.cerruti', 'bool', True,
              'Add the Cerruti stresses of the horizontal tire loads (Eq. 2) [-]'),
)
# fmt: on
