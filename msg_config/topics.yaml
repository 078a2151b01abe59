# Topics, message types, QoS and frames of terrain_soil. Read by the node, the
# bag evaluator and the demo vehicle (terrain_soil.bridge.load_topic_config).
inputs:
  joint_states: {topic: /joint_states, type: sensor_msgs/msg/JointState, qos: sensor}
  odometry: {topic: /odom, type: nav_msgs/msg/Odometry, qos: sensor}
  # Optional separate pose (e.g. GNSS in UTM); '' disables it.
  pose: {topic: '', type: geometry_msgs/msg/PoseStamped, qos: sensor}
outputs:
  # One WrenchStamped per wheel, {wheel} replaced by the wheel name.
  wheel_wrench: {topic: '/terrain_soil/wheels/{wheel}/wrench', type: geometry_msgs/msg/WrenchStamped, qos: reliable}
  # All wheels, one message per tick; layout below and on the layout topic.
  wheel_snapshot: {topic: /terrain_soil/wheels/snapshot, type: std_msgs/msg/Float64MultiArray, qos: reliable}
  vehicle_totals: {topic: /terrain_soil/vehicle, type: std_msgs/msg/Float64MultiArray, qos: reliable}
  # YAML text describing the snapshot and totals layouts (latched).
  layout: {topic: /terrain_soil/layout, type: std_msgs/msg/String, qos: latched}
  diagnostics: {topic: /diagnostics, type: diagnostic_msgs/msg/DiagnosticArray, qos: reliable}
  soil_map: {topic: /terrain_soil/soil_map, type: sensor_msgs/msg/PointCloud2, qos: reliable}
frames:
  world: odom
  # Wheel frames: {wheel} replaced by the wheel name (x forward, y left, z up).
  wheel: '{wheel}'
qos:
  sensor: {reliability: best_effort, history: keep_last, depth: 10, durability: volatile}
  reliable: {reliability: reliable, history: keep_last, depth: 10, durability: volatile}
  latched: {reliability: reliable, history: keep_last, depth: 1, durability: transient_local}
# The all-wheel snapshot (std_msgs/Float64MultiArray):
#   data[0]            model time [s]   (layout.data_offset = 1)
#   data[1 + w*F + f]  wheel w, field f
#   layout.dim[0].label = "wheel=<name>,<name>,..."   (w)
#   layout.dim[1].label = "field=<name>,<name>,..."   (f)
# Fields (units in the name): sinkage_m, force_x_n, force_y_n, force_z_n, torque_n_m,
#   power_w, power_compaction_w, power_longitudinal_bulldozing_w,
#   power_lateral_bulldozing_w, power_shear_w, energy_j, slip,
#   lateral_displacement_m, contact_length_m
# Vehicle totals: data[0] time, then total_power_w, total_energy_j,
#   max_turning_speed_m_s, slide_out_margin (1 - largest lateral demand/capacity), turn_radius_m
