"""
The conditions the paper's Section 4 scenarios are run at.

Speeds, degrees of saturation, turning radii, sinkages and friction angles of
Figs. 5-14, as the paper states them or, where it does not, as
``docs/paper_reproduction.md`` documents the choice. The element's own
geometry is in :mod:`terrain_soil.paper.element`, the grid model's straight run
in :mod:`terrain_soil.paper.resistance`.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    'ELEMENT_SPEED_M_S',
    'FRICTION_ANGLES_DEG',
    'LATERAL_SINKAGE_M',
    'PLAUSIBLE_DENSITY_G_CM3',
    'READ_DEPTH_M',
    'RUT_DEPTHS_M',
    'SATURATIONS_PCT',
    'SATURATION_SPEED_M_S',
    'SENSITIVITY_SPEED_M_S',
    'SINKAGE_SWEEP_RADIUS_M',
    'SINKAGE_SWEEP_SPEED_M_S',
    'SPEEDS_M_S',
    'TURN_RADII_M',
]

#: Speed of Figs. 5-6 [m/s].
ELEMENT_SPEED_M_S = 3.0
#: Speeds of Figs. 7, 9, 10 and 13 [m/s].
SPEEDS_M_S = (1.5, 3.0, 6.0)
#: Degrees of saturation of Fig. 8 [%].
SATURATIONS_PCT = (30.0, 50.0, 70.0)
#: Speed of Fig. 8 [m/s].
SATURATION_SPEED_M_S = 1.5
#: Turning radii of Figs. 9, 10 and 12 [m].
TURN_RADII_M = np.arange(5.0, 100.0 + 0.25, 0.5)
#: Constant tire sinkage of Figs. 9, 10 and 12 [m].
LATERAL_SINKAGE_M = 0.05
#: Speed and turning radius of Fig. 11 [m/s], [m].
SINKAGE_SWEEP_SPEED_M_S = 3.0
SINKAGE_SWEEP_RADIUS_M = 30.0
#: Sinkages (rut depths) of Figs. 11, 13 and 14 [m].
RUT_DEPTHS_M = np.linspace(0.0, 0.30, 601)
#: Friction angles of the sensitivity study, Fig. 14 (cohesion kept at Table 2's) [deg].
FRICTION_ANGLES_DEG = (12.0, 17.0, 22.0, 27.0)
#: Speed of Fig. 14, not stated in the paper [m/s].
SENSITIVITY_SPEED_M_S = 3.0
#: Rut depth at which the speed and friction-angle effects are read off [m].
READ_DEPTH_M = 0.20
#: Densities above this are not plausible for a compacted CL soil 5 cm deep [g/cm^3].
PLAUSIBLE_DENSITY_G_CM3 = 1.9
