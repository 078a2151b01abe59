"""
The saved states of a terrain model: save, check, prepare and swap (a mixin of TerrainModel).

The file format is :mod:`terrain_soil.core.soil_state`; the soil is copied on write
(:mod:`terrain_soil.core.snapshot`), so a save does not stop the loop. Spilled tiles
(:mod:`terrain_soil.core.spill`) are brought back before a save, and a loaded state's
grid takes over the residency.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from terrain_soil.core.results import MECHANISMS
from terrain_soil.core.snapshot import PendingModelSnapshot, PreparedState
from terrain_soil.core.soil_state import (
    check_grid_signature,
    check_wheels,
    read_soil_state,
    SoilState,
    SoilStateError,
    write_soil_state,
)
from terrain_soil.core.spill import bring_back_spilled, move_residency

__all__ = ['SavedStateMixin']


class SavedStateMixin:
    """
    Save and restore of :class:`~terrain_soil.core.model.TerrainModel`.

    The model provides ``_grid``, ``_params``, ``_time_s``, ``_energy``, ``_sinkage``,
    ``_force_x``, ``_force_y``, ``_patches``, ``_stencils``, ``_new_grid``,
    ``_new_stencils`` and ``wheel_names``.
    """

    # --- saved states (the file format: terrain_soil.core.soil_state) ----------------
    def begin_snapshot(self) -> PendingModelSnapshot:
        """
        Start a save at this moment (microseconds): the model part copied, the soil pending.

        :meth:`PendingModelSnapshot.collect` copies the soil in chunks under a lock
        while the model steps on (copy on write, :mod:`terrain_soil.core.snapshot`).
        """
        bring_back_spilled(self._grid)
        return PendingModelSnapshot(self._grid.begin_snapshot(self._time_s), self.model_part())

    def model_part(self) -> dict[str, Any]:
        """Copy the model part of a saved state: time, wheel names, energies, sinkage, forces."""
        return {
            'time_s': self._time_s,
            'wheel_names': tuple(self.wheel_names),
            'energy_j': self._energy.copy(),
            'sinkage_m': self._sinkage.copy(),
            'force_x_n': self._force_x.copy(),
            'force_y_n': self._force_y.copy(),
        }

    def snapshot_state(self) -> SoilState:
        """Copy the soil (relaxed to the model time) and model state at once."""
        return self.begin_snapshot().collect()

    def check_state(self, state: SoilState) -> None:
        """Raise SoilStateError, naming what differs, for a state of another grid or wheel set."""
        check_grid_signature(state, self._grid.signature)
        check_wheels(state, self.wheel_names, len(MECHANISMS))

    def prepare_state(self, state: SoilState) -> PreparedState:
        """
        Check a saved state and build its grid (slow, touches nothing of this model).

        Raises
        ------
        SoilStateError
            For a state of another grid or wheel set, or too large for the memory.

        """
        self.check_state(state)
        return self.prepare_grid(state)

    def prepare_grid(self, state: SoilState) -> PreparedState:
        """Build the grid of a saved state whose signature was checked (see prepare_state)."""
        time_s = state.time_s if state.has_model else self._time_s
        grid = self._new_grid()
        try:
            grid.restore(state, time_s)
        except MemoryError as err:
            raise SoilStateError(
                f'{state.where} holds {state.n_tiles} tiles, more than this memory holds'
            ) from err
        return PreparedState(state, grid)

    def swap_state(self, prepared: PreparedState, rows: slice | None = None) -> bool:
        """
        Put a prepared state in place of this one (fast): the ruts exactly, time, energies.

        ``rows`` picks this model's wheels from the state's (a fleet's save holds all
        vehicles' wheels); all of them when omitted.

        Returns
        -------
        bool
            True when the model state came back too; False for a soil-only file (of
            the older format: the model time and energies are kept).

        """
        state = prepared.state
        move_residency(self._grid, prepared.grid, self._params)
        self._grid = prepared.grid
        # Element indices cached for the old grid do not apply to the new one.
        self._stencils = self._new_stencils()
        self._patches = None
        if not state.has_model:
            return False
        rows = slice(None) if rows is None else rows
        self._time_s = float(state.time_s)
        self._energy = np.array(state.energy_j[rows], dtype=float)
        self._sinkage = np.array(state.sinkage_m[rows], dtype=float)
        self._force_x = np.array(state.force_x_n[rows], dtype=float)
        self._force_y = np.array(state.force_y_n[rows], dtype=float)
        return True

    def restore_state(self, state: SoilState) -> bool:
        """Put a saved state in place (prepare_state, swap_state); on an error nothing changes."""
        return self.swap_state(self.prepare_state(state))

    def save_state(self, path: str | Path) -> None:
        """Write the soil and model state atomically (snapshot_state, write_soil_state)."""
        write_soil_state(self.snapshot_state(), path)

    def load_state(self, path: str | Path) -> bool:
        """
        Restore a saved state: read_soil_state, then restore_state (same returns).

        Raises
        ------
        SoilStateError
            For a file that is missing, not a regular file, damaged, of another grid or
            of another wheel set; the state is unchanged then.

        """
        return self.restore_state(read_soil_state(path))
