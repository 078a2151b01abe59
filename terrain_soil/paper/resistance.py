"""
Motion resistance of one tire: the incumbent semi-empirical equations beside the grid model.

The WES / Wismer-Luth and Brixius equations
(:mod:`terrain_soil.physics.semi_empirical`) at the soil's rating cone index,
and the grid model (:class:`~terrain_soil.core.model.TerrainModel`) driving the
vehicle straight on fresh soil.
"""

from __future__ import annotations

import numpy as np
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import TerrainParams
from terrain_soil.core.vehicle import wheel_states_from_vehicle
from terrain_soil.physics import semi_empirical

__all__ = [
    'RESISTANCE_AVERAGE_S',
    'RESISTANCE_DT_S',
    'RESISTANCE_DURATION_S',
    'RESISTANCE_SPEED_M_S',
    'motion_resistance_comparison',
]

#: Straight run of the grid model for its motion resistance: speed [m/s], length [s],
#: step [s] and averaging window at its end [s].
RESISTANCE_SPEED_M_S = 3.0
RESISTANCE_DURATION_S = 4.0
RESISTANCE_DT_S = 0.01
RESISTANCE_AVERAGE_S = 1.0


def motion_resistance_comparison(params: TerrainParams) -> dict[str, float]:
    """
    Motion resistance coefficient of one tire: WES/Brixius equations and the grid model.

    The semi-empirical numbers use the soil's rating cone index. The grid model
    drives the vehicle straight on fresh soil, free rolling, and its motion
    resistance per wheel is the compaction plus longitudinal bulldozing power
    over the speed, averaged over the end of the run.

    Parameters
    ----------
    params : TerrainParams
        Vehicle, tire and soil parameters.

    Returns
    -------
    dict
        ``wes_mobility_number``, ``wismer_luth_wheel_numeric``,
        ``wismer_luth_resistance_ratio``, ``brixius_mobility_number``,
        ``brixius_resistance_ratio``, ``model_front_resistance_ratio`` (first axle,
        fresh soil), ``model_mean_resistance_ratio`` (all wheels), all [-].

    """
    cone_index_pa = params.rating_cone_index_pa
    tire = (
        params['vehicle.tire_width_m'],
        params['vehicle.tire_diameter_m'],
        params.wheel_load_n,
        params['vehicle.tire_deflection_m'],
        params['vehicle.tire_section_height_m'],
    )
    wes = float(semi_empirical.wes_clay_mobility_number(cone_index_pa, *tire))
    wheel_numeric = float(semi_empirical.wismer_luth_wheel_numeric(cone_index_pa, *tire[:3]))
    brixius = float(semi_empirical.brixius_mobility_number(cone_index_pa, *tire))

    model = TerrainModel(params)
    v = RESISTANCE_SPEED_M_S
    dt = RESISTANCE_DT_S
    n_steps = int(round(RESISTANCE_DURATION_S / dt))
    n_average = int(round(RESISTANCE_AVERAGE_S / dt))
    # Free rolling: the tire's rolling radius is its centre height over the flat patch.
    spin = np.full(len(params.wheel_names), v / model.rolling_radius_m)
    resisted_power = np.zeros(len(params.wheel_names))
    for k in range(n_steps):
        wheels = wheel_states_from_vehicle(
            params,
            x_m=v * k * dt,
            y_m=0.0,
            yaw_rad=0.0,
            vx_m_s=v,
            vy_m_s=0.0,
            yaw_rate_rad_s=0.0,
            spin_rad_s=spin,
        )
        result = model.step(dt, wheels)
        if k >= n_steps - n_average:
            resisted_power += result.power_compaction_w + result.power_longitudinal_bulldozing_w
    ratio = resisted_power / n_average / v / params.wheel_load_n
    x = np.asarray(params['vehicle.wheel_x_m'], dtype=float)
    return {
        'wes_mobility_number': wes,
        'wismer_luth_wheel_numeric': wheel_numeric,
        'wismer_luth_resistance_ratio': float(
            semi_empirical.wismer_luth_motion_resistance_ratio(wheel_numeric)
        ),
        'brixius_mobility_number': brixius,
        'brixius_resistance_ratio': float(semi_empirical.brixius_motion_resistance_ratio(brixius)),
        'model_front_resistance_ratio': float(np.mean(ratio[x == x.max()])),
        'model_mean_resistance_ratio': float(np.mean(ratio)),
    }
