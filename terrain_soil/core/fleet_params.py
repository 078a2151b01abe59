"""
The vehicles of a fleet from the ``vehicles.*`` parameters (one schema for node and evaluator).

``vehicles.names: [lead, follower]`` with ``vehicles.params_files`` names several
vehicles on one soil. Each file is an ordinary parameters file (``config/stryker_cl.yaml``
serves): its ``vehicle.*`` values, with a URDF's under them when it names one, make the
vehicle; its other sections are not used, because the fleet drives on the soil, grid and
model of the parameters that name the vehicles. ``''`` as a file is those parameters'
own ``vehicle.*`` values. See docs/fleet.md.
"""

from __future__ import annotations

from pathlib import Path
import re
from typing import Any

from terrain_soil.core.params import load_params_file, ParamError, TerrainParams

__all__ = ['VEHICLE_NAME', 'fleet_names', 'fleet_vehicles']

#: A vehicle name: one ROS name token, so that /<name>/joint_states is a valid topic.
VEHICLE_NAME = re.compile(r'[A-Za-z][A-Za-z0-9_]*\Z')


def fleet_names(params: TerrainParams) -> list[str] | None:
    """
    Return the fleet's vehicle names, or None for the one unnamed vehicle (``['']``).

    Raises
    ------
    ParamError
        For a name that is not a ROS name token, or a name given twice.

    """
    names = [str(n) for n in params['vehicles.names']]
    if names == ['']:
        return None
    for name in names:
        if not VEHICLE_NAME.match(name):
            raise ParamError(
                f'vehicles.names: {name!r} is not a vehicle name; use letters, digits and _ '
                "starting with a letter (it becomes the topic namespace /<name>/), or [''] "
                'for one unnamed vehicle'
            )
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ParamError(f'vehicles.names: {", ".join(twice)} given more than once')
    return names


def fleet_vehicles(params: TerrainParams) -> dict[str, dict[str, Any]] | None:
    """
    Read each named vehicle's ``vehicle.*`` values, or None for the one unnamed vehicle.

    Parameters
    ----------
    params : TerrainParams
        The parameters that name the vehicles (``vehicles.names``,
        ``vehicles.params_files``) and give the soil, grid and model of all.

    Returns
    -------
    dict or None
        ``{name: {vehicle.* name: value}}`` in ``vehicles.names`` order: each vehicle's
        complete, validated vehicle section, ready for
        :class:`~terrain_soil.core.fleet.FleetModel` with ``soil=params``.

    Raises
    ------
    ParamError
        For bad names, a number of files that is neither 1 nor one per name, or a file
        that cannot be read or holds invalid values (one line naming the vehicle).

    """
    names = fleet_names(params)
    if names is None:
        return None
    files = [str(f) for f in params['vehicles.params_files']]
    if len(files) == 1:
        files = files * len(names)
    if len(files) != len(names):
        raise ParamError(
            f'vehicles.params_files has {len(files)} entries for {len(names)} vehicles '
            f'({", ".join(names)}): give one per vehicle, or one for all'
        )
    own = _vehicle_section(params.values)
    read: dict[Path, dict[str, Any]] = {}
    vehicles: dict[str, dict[str, Any]] = {}
    for name, given in zip(names, files):
        if not given.strip():
            vehicles[name] = dict(own)
            continue
        path = Path(given.strip()).expanduser()
        if path not in read:
            try:
                values, _ = load_params_file(path)
            except ParamError as err:
                raise ParamError(f'vehicle {name!r} (vehicles.params_files): {err}') from err
            read[path] = _vehicle_section(values)
        vehicles[name] = dict(read[path])
    return vehicles


def _vehicle_section(values: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in values.items() if k.startswith('vehicle.')}
