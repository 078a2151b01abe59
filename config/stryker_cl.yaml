# terrain_soil parameters: the Stryker 8x8 ICV (paper Table 1) on USCS CL soil of the
# Ethan Allen Firing Range terrain code (paper Table 2). A ROS 2 parameters file:
#   terrain_soil_node --ros-args --params-file config/stryker_cl.yaml
# Values not in the paper carry their source or calibration in their comment.
# Generated from the schema: python -m terrain_soil.core.params --yaml > config/stryker_cl.yaml
terrain_soil:
  ros__parameters:
    # Rate of the model step and of the all-wheel outputs [Hz]
    update_rate_hz: 100.0
    # Rate of the per-wheel WrenchStamped outputs, at most update_rate_hz [Hz]
    wrench_rate_hz: 100.0
    # Rate of the soil-map PointCloud2 [Hz]
    map_rate_hz: 1.0
    # Radius around the vehicle covered by the soil map [m]
    map_radius_m: 6.0
    # Inputs older than this give zero forces and a diagnostics warning [s]
    stale_input_timeout_s: 0.5
    # Odometry speeds above this are rejected as absurd [m/s]
    max_plausible_speed_m_s: 40.0
    # Wheel spin rates above this (either way) are rejected as absurd: 200 rad/s is 100 m/s at the Stryker rim, 20 m/s on a 0.1 m robot wheel [rad/s]
    max_plausible_spin_rad_s: 200.0
    # Odometry yaw rates above this (either way) are rejected as absurd; 10 rad/s is a skid-steer robot spinning on the spot [rad/s]
    max_plausible_yaw_rate_rad_s: 10.0
    # Odometry and pose positions with x or y beyond this (either way) are rejected as outside the world; 1e7 m admits UTM coordinates (northings reach 1e7 m) [m]
    max_world_coordinate_m: 10000000.0
    # No joint states needed: each wheel spins as it would rolling without slip at its centre's longitudinal speed from the odometry twist (yaw rate included) over the rolling radius, so longitudinal slip and its shear are zero by assumption, not measured; spin rates of joint states are ignored, their steer angles used [-]
    assume_rolling: false
    # Tick on a thread of its own on a steady clock (terrain_soil/ros/loop_thread.py) instead of the executor's timer, on wall time only. It costs the loop less and reaches a higher rate at 1 kHz with one vehicle, but its steps share the GIL with the executor's callbacks: with a fleet's many inputs it is slower (README, Speed), so off by default [-]
    loop_thread: false
    # Soil state file written by ~/save_soil and read by ~/load_soil; '~' is expanded [path]
    soil_state_file: "~/.ros/terrain_soil_state.npz"
    vehicles:
      # Names of several vehicles on one soil: inputs /<name>/joint_states and /<name>/odom, outputs under /terrain_soil/<name>/; [''] is one unnamed vehicle on the topics of msg_config/topics.yaml [-]
      names: [""]
      # Parameters file of each vehicle in vehicles.names order, whose vehicle.* section makes it (config/stryker_cl.yaml serves); '' is this node's own vehicle.* values; one entry serves every vehicle; '~' is expanded [path]
      params_files: [""]
    vehicle:
      # URDF of the vehicle (README, "Vehicle from a URDF"): its wheels, joints, tire size and mass replace the defaults, values set in the parameters file replace the URDF's; '' is off; '~' is expanded [path]
      urdf_file: ""
      # Take the URDF from the /robot_description topic (std_msgs/String, transient local, as robot_state_publisher offers it) when vehicle.urdf_file is empty [-]
      use_robot_description: false
      # URDF link whose frame the wheel positions are given in (the odometry's child frame); '' is the URDF's root link [-]
      base_frame: ""
      # Vehicle weight (Table 1), shared by the wheels as equal springs under a rigid plane through the CG (vehicle.cg_x_m, cg_y_m; README, "Wheel loads") [kN]
      weight_kn: 169.0
      # Centre of gravity forward of the base frame; sets the static wheel loads. A URDF's inertials give it; 0 with the wheels centred on the base frame (the Stryker's axle stations) is the paper's equal loads [m]
      cg_x_m: 0.0
      # Centre of gravity left of the base frame, as vehicle.cg_x_m [m]
      cg_y_m: 0.0
      # Height of the centre of gravity above the ground: the load transfer of the odometry's longitudinal and lateral accelerations, W a h / g; 0 is no transfer (the paper's loads); a URDF's inertials give it [m]
      cg_height_m: 0.0
      # Time constant of the first-order low-pass on the body accelerations taken from the odometry twist for the load transfer, so that odometry noise does not jump the loads; 0 is unfiltered [s]
      accel_filter_s: 0.1
      # Top speed of the vehicle, caps the reported turning speed (paper 4.1) [m/s]
      max_speed_m_s: 27.0
      # Tire diameter (Table 1) [m]
      tire_diameter_m: 1.118
      # Tire section width (Table 1) [m]
      tire_width_m: 0.279
      # Tire section height (Table 1) [m]
      tire_section_height_m: 0.552
      # Contact stress under a tire: 'uniform' (the paper's reading: the load spread evenly over a flat patch that grows with sinkage) or 'keller2005' (Keller 2005's footprint and stress profile, as SoilFlex); see README [-]
      contact_model: "uniform"
      # Tire inflation pressure, for the keller2005 footprint (not in the paper; 207 kPa = 30 psi, the SoilFlex reference case's value) [kPa]
      inflation_pressure_kpa: 207.0
      # Tire maker's recommended inflation at this load, for the keller2005 footprint (not in the paper; as inflation_pressure_kpa) [kPa]
      recommended_inflation_pressure_kpa: 207.0
      # Tire deflection on soil, sets the contact length and pressure (not in the paper; calibrated to its Fig. 5-8 results, see docs/paper_reproduction.md: 7 % of the section height, in the plausible 0.03-0.12 m) [m]
      tire_deflection_m: 0.04
      # Wheel names, axle 1 at the front, l/r side [-]
      wheel_names: ["wheel_1l", "wheel_1r", "wheel_2l", "wheel_2r", "wheel_3l", "wheel_3r", "wheel_4l", "wheel_4r"]
      # JointState names of the wheel spin joints, in wheel_names order [-]
      spin_joint_names: ["wheel_1l_joint", "wheel_1r_joint", "wheel_2l_joint", "wheel_2r_joint", "wheel_3l_joint", "wheel_3r_joint", "wheel_4l_joint", "wheel_4r_joint"]
      # Sign of each spin joint, in wheel_names order, 1.0 or -1.0: -1 where its axis points right (a mirrored URDF axis 0 -1 0), whose velocity is negative going forward; the joint-state velocity times the sign is the forward spin. One entry is the sign of every wheel (ROS parameter files cannot hold an empty list); a URDF gives one per wheel [-]
      spin_joint_signs: [1.0]
      # JointState names of steering joints, '' where a wheel does not steer; the Stryker steers its two front axles (a joint that never comes leaves the wheel straight) [-]
      steer_joint_names: ["wheel_1l_steer_joint", "wheel_1r_steer_joint", "wheel_2l_steer_joint", "wheel_2r_steer_joint", "", "", "", ""]
      # Wheel positions forward of the base frame (estimated Stryker axle stations) [m]
      wheel_x_m: [1.95, 1.95, 0.75, 0.75, -0.75, -0.75, -1.95, -1.95]
      # Wheel positions left of the base frame (track 2.3 m) [m]
      wheel_y_m: [1.15, -1.15, 1.15, -1.15, 1.15, -1.15, 1.15, -1.15]
      # 'wheeled' (the wheel_* and tire_* parameters) or 'tracked' (the track_* and sprocket_* parameters: each track is one 'wheel' of the outputs, docs/tracks.md) [-]
      kind: "wheeled"
      # Track names of a tracked vehicle, the wheel names of its outputs [-]
      track_names: ["track_left", "track_right"]
      # JointState names of the drive sprockets, in track_names order; their spin times vehicle.sprocket_radius_m is the track speed [-]
      sprocket_joint_names: ["sprocket_left_joint", "sprocket_right_joint"]
      # Pitch radius of the drive sprockets (M113: 10 teeth on a 0.152 m track pitch) [m]
      sprocket_radius_m: 0.247
      # Length of track on the ground (M113) [m]
      track_contact_length_m: 2.67
      # Track (shoe) width (M113) [m]
      track_width_m: 0.38
      # Track centrelines left of the base frame, in track_names order (M113 tread 2.16 m) [m]
      track_y_m: [1.08, -1.08]
      # Road wheels on the ground per track; the soil is loaded under each [-]
      road_wheels_per_track: 5
      # Peak over mean track pressure (Wong's multi-peak distribution): 1 is a rigid track (uniform pressure), 2-4 a flexible one; docs/tracks.md [-]
      track_peak_to_mean_ratio: 1.0
    soil:
      # Rating cone index, used only by the semi-empirical comparison (Table 2) [kPa]
      rci_kpa: 552.0
      # Initial bulk density of the undisturbed soil (Table 2) [g/cm^3]
      bulk_density_g_cm3: 1.25
      # Degree of saturation of the soil, S_1 of Eq. 3 (Table 2) [%]
      saturation_pct: 50.0
      # Cohesion c (Table 2) [kPa]
      cohesion_kpa: 27.4
      # Angle of internal friction phi (Table 2) [deg]
      friction_angle_deg: 17.0
      # Shear deformation modulus K (Table 2) [m]
      shear_modulus_m: 0.1
      # Rebound constant (Table 2) [g/cm^3]
      rebound_g_cm3: 0.02
      # Deformation time constant tau (paper 4.1) [s]
      time_constant_s: 0.2
      # Compression index C, density gained per decade of stress (not in the paper; calibrated to its Fig. 5-8 results, see docs/paper_reproduction.md: the upper end of the 0.1-0.4 range of Larson et al. 1980 for fine-grained soils) [g/cm^3]
      compression_index_g_cm3: 0.4
      # Largest stress the undisturbed soil has carried, sigma_k of Eq. 3: the virgin curve passes through (this stress, bulk density + rebound) at the reference saturation (not in the paper; calibrated to its Fig. 5-8 results, see docs/paper_reproduction.md) [kPa]
      preconsolidation_stress_kpa: 100.0
      # Saturation S_k at which the virgin curve was measured (Eq. 3) [%]
      reference_saturation_pct: 50.0
      # S_T of Eq. 3, density change per unit degree of saturation at a given stress (not in the paper; calibrated to its Fig. 8 result, see docs/paper_reproduction.md) [g/cm^3]
      saturation_slope_g_cm3: 0.24
      # Froehlich concentration factor of Eq. 1; 3 is Boussinesq, 4-6 softer soils. 3 uses the exact rectangle solution, other values an integration accurate to 1 % (README) [-]
      concentration_factor: 3.0
      # Density of the soil solids rho_s, which with the water content sets the zero-air-voids limit of compaction (not in the paper; 2.70 is typical of clay minerals, e.g. Hillel 1998 Table 2.1: 2.6-2.75 for clays) [g/cm^3]
      particle_density_g_cm3: 2.7
      # Stress that drives compaction (Eq. 3): 'vertical' sigma_z (the paper) or 'mean' normal stress p of the same loads (SoilFlex, O'Sullivan and Robertson 1996; Soehne's radial stresses; needs concentration_factor > 2) [-]
      compaction_stress: "vertical"
      # Terrain-code map YAML (docs/maps.md): each column takes the soil of its code, the soil.* parameters outside the map; '' is one soil everywhere; '~' is expanded [path]
      map_file: ""
    grid:
      # Horizontal size of a soil column [m]
      resolution_m: 0.05
      # Columns along each side of a lazily allocated tile, a power of two [-]
      tile_cells: 32
      # Depths of the bottoms of the soil layers, increasing, the last >= 0.5 [m]
      layer_bottoms_m: [0.025, 0.075, 0.125, 0.2, 0.3, 0.4, 0.5]
      # Stress is evaluated this many layer depths beyond the contact patch; 0.5 keeps sinkage within 0.7 % and compaction energy within 1 % of 2.0 (measured, see README) [-]
      reach_depth_ratio: 0.5
      # Deep layers use cells 2^k columns wide, the largest within this times the layer depth (stress at depth z varies over lengths of order z); 0 keeps every layer at grid.resolution_m. 0.75 changes sinkage by 0.5 % and compaction energy by 0.1 % against 0, with 40 % of the elements (measured) [-]
      coarsen_depth_ratio: 0.75
      # Tiles farther than this from every wheel are written to grid.spill_dir and read back exactly when a wheel comes near again, so memory depends on this radius, not on the distance driven (docs/memory.md); 0 keeps every tile in memory [m]
      resident_radius_m: 100.0
      # Folder of the spilled tiles: a session folder of their own inside it, removed when the node or evaluator ends; '' is the system's temporary folder; '~' is expanded [path]
      spill_dir: ""
    model:
      # Below this wheel speed no compaction resistance force is applied (its power is still counted) [m/s]
      min_speed_m_s: 0.05
      # Stress at an element is taken at its depth below the current (rutted) surface, and the bulldozing wedge at the sinkage below the surface ahead; false: below the original surface (the paper is silent) [-]
      depth_from_surface: true
      # Add the Cerruti stresses of the horizontal tire loads (Eq. 2) [-]
      cerruti: true
