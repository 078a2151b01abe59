"""
Physical constants of terrain_soil, in SI units; every module imports them from here.

References
----------
.. [1] BIPM (2019). The International System of Units (SI), 9th ed.: standard
   acceleration of gravity g_n = 9.80665 m/s^2 (3rd CGPM, 1901).

"""

from __future__ import annotations

__all__ = ['STANDARD_GRAVITY_M_S2']

#: Standard acceleration of gravity g_n [m/s^2].
STANDARD_GRAVITY_M_S2 = 9.80665
