"""
The soil grid's residency from the parameters: which tiles stay in memory on a long drive.

:func:`attach_residency` gives a grid a :class:`~terrain_soil.core.residency.Residency`
for ``grid.resident_radius_m`` and ``grid.spill_dir`` (none for a radius of 0): tiles
farther than the radius from every vehicle go to a
:class:`~terrain_soil.core.tile_store.TileStore` in a session folder of their own and
come back exactly when a vehicle returns, and the tiles ahead of the vehicles are
allocated before the step needs them. :func:`keep_resident` is the models' call after a
step; it never raises, a store that cannot be written (a full disk) keeps the tiles in
memory and is said in one line. See docs/memory.md.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
import tempfile

import numpy as np
from numpy.typing import NDArray
from terrain_soil.core.grid import SoilGrid
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.core.residency import Residency
from terrain_soil.core.tile_store import grid_signature, TileStore, TileStoreError

__all__ = [
    'STENCIL_REACH_M',
    'attach_residency',
    'bring_back_spilled',
    'keep_resident',
    'move_residency',
    'spill_counts',
    'world_velocity',
]

#: Farthest soil a wheel's stencils touch from its centre, beyond half its patch [m].
STENCIL_REACH_M = 1.5


def attach_residency(grid: SoilGrid, params: TerrainParams) -> Residency | None:
    """
    Give ``grid`` the residency of the parameters (``grid.residency``); None for radius 0.

    The store's session folder and writer thread start with its first spilled tile, so a
    model that never drives beyond the radius writes nothing.

    Raises
    ------
    ParamError
        For a radius too small for the wheels' reach (one line), or a spill folder that
        cannot be used.

    """
    radius_m = float(params['grid.resident_radius_m'])
    if radius_m <= 0.0:
        grid.residency = None
        return None
    signature = grid_signature(grid)
    folder = str(params['grid.spill_dir']).strip()
    if folder:
        directory = Path(folder).expanduser()
    else:
        # One folder per grid kind in the system's temporary folder, so that runs with
        # other grids never meet the manifest of another.
        digest = hashlib.sha256(json.dumps(signature, sort_keys=True).encode()).hexdigest()
        directory = Path(tempfile.gettempdir()) / 'terrain_soil_spill' / digest[:12]
    try:
        store = TileStore(directory, signature=signature)
    except TileStoreError as err:
        cause = err.__cause__
        why = cause.strerror if isinstance(cause, OSError) and cause.strerror else str(err)
        raise ParamError(
            f'grid.spill_dir: {directory} cannot be used ({why}); give a folder this user '
            'may write, or grid.resident_radius_m: 0 to keep every tile in memory'
        ) from err
    try:
        residency = Residency(grid, store, radius_m, reach_m=STENCIL_REACH_M)
    except ValueError as err:
        store.close()
        raise ParamError(
            f'grid.resident_radius_m = {radius_m:g} m is too small: {err}; use a larger '
            'radius, or 0 to keep every tile in memory'
        ) from err
    grid.residency = residency
    return residency


def keep_resident(
    grid: SoilGrid, x_m: NDArray, y_m: NDArray, vx_m_s: NDArray, vy_m_s: NDArray
) -> str | None:
    """
    Do one step's share of spilling and allocating ahead for wheels at these points.

    ``x_m, y_m`` are the wheel centres and ``vx_m_s, vy_m_s`` their velocities in the
    world frame. Returns None, or the one-line note of a store that could not be
    written (the tiles then stay in memory and spilling stops).
    """
    residency = grid.residency
    if residency is None:
        return None
    points = np.column_stack((x_m, y_m))
    velocity = np.column_stack((vx_m_s, vy_m_s))
    try:
        residency.maintain(points, velocity)
    except TileStoreError as err:
        return f'soil tiles kept in memory, spilling stopped: {err}'
    return None


def world_velocity(
    heading_rad: NDArray, vx_m_s: NDArray, vy_m_s: NDArray
) -> tuple[NDArray, NDArray]:
    """Rotate wheel-frame velocities into the world frame [m/s]."""
    c, s = np.cos(heading_rad), np.sin(heading_rad)
    return c * vx_m_s - s * vy_m_s, s * vx_m_s + c * vy_m_s


def spill_counts(grid: SoilGrid) -> dict[str, int]:
    """Return the residency's counts (spilled, restored, ...) and tiles held on disk."""
    residency = grid.residency
    if residency is None:
        return {}
    return {**residency.counts, 'on_disk': len(residency.store)}


def bring_back_spilled(grid: SoilGrid) -> int:
    """Restore every spilled tile into the grid (before a save); return how many."""
    residency = grid.residency
    return 0 if residency is None else residency.restore_all()


def move_residency(old: SoilGrid, new: SoilGrid, params: TerrainParams) -> None:
    """
    Hand the residency over to a loaded state's grid: the old store closes, a new one opens.

    Idempotent, so that every vehicle of a fleet may call it for the one grid.
    """
    if old is new:
        return
    if old.residency is not None:
        old.residency.close()
        old.residency = None
        attach_residency(new, params)
