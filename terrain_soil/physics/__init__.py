"""
Pure, vectorized physics of the terrain_soil model (SI units, radians).

Every function takes NumPy arrays and broadcasts; nothing here imports ROS.
Each docstring names the equation of the source paper it implements.
"""

from terrain_soil.physics.bulldozing import (
    failure_plane_angle_rad,
    flow_value,
    longitudinal_wedge_height,
    passive_bulldozing_force,
)
from terrain_soil.physics.compaction import (
    compaction_power_w,
    compaction_step,
    CompactionLaw,
    virgin_compression_density,
)
from terrain_soil.physics.constants import STANDARD_GRAVITY_M_S2
from terrain_soil.physics.contact import contact_patch, flat_contact_length_m, rolling_radius_m
from terrain_soil.physics.shear import janosi_hanamoto_shear_stress, janosi_hanamoto_thrust
from terrain_soil.physics.stress import (
    boussinesq_sigma_z,
    cerruti_sigma_z,
    froehlich_patch_sigma_z,
    patch_sigma_z,
    rectangle_shear_sigma_z,
    rectangle_sigma_z,
)
from terrain_soil.physics.turning import (
    lateral_bulldozing_capacity_n,
    lateral_displacement_m,
    lateral_force_demand_n,
    lateral_power_w,
    lateral_shear_capacity_n,
    max_turning_speed_m_s,
)

__all__ = [
    'STANDARD_GRAVITY_M_S2',
    'CompactionLaw',
    'boussinesq_sigma_z',
    'cerruti_sigma_z',
    'compaction_power_w',
    'compaction_step',
    'contact_patch',
    'failure_plane_angle_rad',
    'flat_contact_length_m',
    'flow_value',
    'froehlich_patch_sigma_z',
    'janosi_hanamoto_shear_stress',
    'janosi_hanamoto_thrust',
    'lateral_bulldozing_capacity_n',
    'lateral_displacement_m',
    'lateral_force_demand_n',
    'lateral_power_w',
    'lateral_shear_capacity_n',
    'longitudinal_wedge_height',
    'max_turning_speed_m_s',
    'passive_bulldozing_force',
    'patch_sigma_z',
    'rectangle_shear_sigma_z',
    'rectangle_sigma_z',
    'rolling_radius_m',
    'virgin_compression_density',
]
