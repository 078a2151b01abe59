"""
FleetModel: several vehicles on one soil, compacting it together in every step.

Each vehicle has its own ``vehicle.*`` parameters (wheeled with its own tire,
rigid, tracked) and so its own contact model, stencils and forces: it is a
:class:`~terrain_soil.core.model.TerrainModel` of its own. All of them share one
:class:`~terrain_soil.core.grid.SoilGrid` of one soil, and a step is the phases of
:mod:`terrain_soil.core.soil_step` over all of them at once: every vehicle loads
the grid, the stresses of all patches on an element add up and the soil compacts
once (Eq. 3 at the summed stress), then each vehicle's sinkage and forces follow
from the new densities. A follower therefore drives in the leader's ruts, and two
vehicles side by side compact the soil between them as one load. See docs/fleet.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from terrain_soil.core.grid import SoilGrid
from terrain_soil.core.model import TerrainModel
from terrain_soil.core.params import ParamError, TerrainParams
from terrain_soil.core.results import MECHANISMS, StepResult
from terrain_soil.core.snapshot import PendingModelSnapshot, PreparedState
from terrain_soil.core.soil_state import (
    check_grid_signature,
    check_wheels,
    read_soil_state,
    SoilState,
    write_soil_state,
)
from terrain_soil.core.soil_step import compact
from terrain_soil.core.spill import bring_back_spilled
from terrain_soil.core.vehicle import ModelError, WheelStates

__all__ = ['FleetModel', 'SHARED_SECTIONS']

# The per-wheel fields of a saved state's model part.
_ROW_FIELDS = ('energy_j', 'sinkage_m', 'force_x_n', 'force_y_n')

#: Parameter sections every vehicle of a fleet shares: they define the one grid and soil.
SHARED_SECTIONS = ('grid.', 'soil.', 'model.')


def _as_params(name: str, value: TerrainParams | Mapping[str, Any] | None) -> TerrainParams:
    if isinstance(value, TerrainParams):
        return value
    try:
        return TerrainParams.from_mapping(value)
    except ParamError as err:
        raise ParamError(f'vehicle {name!r}: {err}') from err


def _given(value: TerrainParams | Mapping[str, Any] | None) -> Mapping[str, Any]:
    """Return the values a vehicle's parameters state: all of a TerrainParams', a mapping's own."""
    if isinstance(value, TerrainParams):
        return value.values
    return value or {}


class FleetModel:
    """
    Several vehicles' wheels on one deformable soil, stepped together.

    Parameters
    ----------
    vehicles : Mapping of str to TerrainParams or Mapping
        The vehicles by name, in output order: validated parameters (e.g. of a
        params file, :meth:`TerrainParams.from_yaml`) or flat schema mappings. Their
        ``vehicle.*`` values make each vehicle.
    soil : TerrainParams or Mapping, optional
        The ``grid.*``, ``soil.*`` and ``model.*`` values of the one grid and soil;
        default the first vehicle's.

    Raises
    ------
    ParamError
        For no vehicle, invalid parameters, or a vehicle whose parameters state a
        ``grid.*``, ``soil.*`` or ``model.*`` value other than the fleet's (one line
        naming the vehicle and the key): all vehicles drive on one soil.

    """

    def __init__(
        self,
        vehicles: Mapping[str, TerrainParams | Mapping[str, Any]],
        *,
        soil: TerrainParams | Mapping[str, Any] | None = None,
    ) -> None:
        names = [str(n) for n in vehicles]
        if not names:
            raise ParamError('a fleet needs at least one vehicle: give vehicles={name: params}')
        given = dict(zip(names, vehicles.values()))
        params = {n: _as_params(n, v) for n, v in given.items()}
        shared = params[names[0]] if soil is None else _as_params('(soil)', soil)
        source = f'vehicle {names[0]!r}' if soil is None else 'the fleet soil'
        for n in names:
            for key in _given(given[n]):
                value = params[n].values.get(key)
                if key.startswith(SHARED_SECTIONS) and value != shared.values.get(key):
                    raise ParamError(
                        f'vehicle {n!r} has {key} = {value!r} but {source} has '
                        f'{shared.values[key]!r}: all vehicles drive on one soil; give '
                        'grid.*, soil.* and model.* once (FleetModel soil=...)'
                    )
        models: dict[str, TerrainModel] = {}
        grid = None
        for n in names:
            own = {k: v for k, v in params[n].values.items() if k.startswith('vehicle.')}
            try:
                p = shared.replace(own)
            except ParamError as err:
                raise ParamError(f'vehicle {n!r}: {err}') from err
            models[n] = TerrainModel(p, grid=grid)
            grid = models[n].grid
        self._models = models
        self._grid = grid
        # The owner of the grid (and of its spill store).
        self._first = models[names[0]]
        self._n_elements = 0

    @property
    def names(self) -> list[str]:
        """Vehicle names in output order."""
        return list(self._models)

    @property
    def models(self) -> dict[str, TerrainModel]:
        """Return each vehicle's model (its parameters, patches, stencils; they share the grid)."""
        return dict(self._models)

    @property
    def grid(self) -> SoilGrid:
        """Return the one soil state."""
        return self._grid

    @property
    def time_s(self) -> float:
        """Model time: the sum of the step lengths since the last reset [s]."""
        return next(iter(self._models.values())).time_s

    @property
    def n_elements(self) -> int:
        """Distinct soil elements the last step compacted, over all vehicles [-]."""
        return self._n_elements

    def reset(self) -> None:
        """Undisturbed soil, zero energies, model time 0, for every vehicle."""
        for model in self._models.values():
            model.reset()
        self._n_elements = 0

    def idle(self, gap_s: float) -> None:
        """Let the soil rest for ``gap_s`` without a step (see :meth:`TerrainModel.idle`) [s]."""
        self._grid.shift_last_update(gap_s)

    @property
    def wheel_names(self) -> list[str]:
        """Every vehicle's wheels (or tracks) as ``<vehicle>/<wheel>``, in output order."""
        return [f'{n}/{w}' for n, m in self._models.items() for w in m.wheel_names]

    @property
    def params(self) -> TerrainParams:
        """Return the first vehicle's parameters (the grid, soil and model values of all)."""
        return next(iter(self._models.values())).params

    @property
    def relaxation_time_s(self) -> Any:
        """Return the soil's deformation time constant(s) (see TerrainModel) [s]."""
        return next(iter(self._models.values())).relaxation_time_s

    @property
    def spill_note(self) -> str | None:
        """Return the one-line note of a spill store that could not be written, or None."""
        return self._first.spill_note

    def close(self) -> None:
        """Close the soil's spill store (see :meth:`TerrainModel.close`)."""
        self._first.close()

    def zero_results(self) -> dict[str, StepResult]:
        """Zero-force results of every vehicle at its current sinkage (stale inputs)."""
        return {n: m.zero_result() for n, m in self._models.items()}

    def update_parameters(self, changes: Mapping[str, Any]) -> None:
        """
        Change non-structural soil or model parameters of every vehicle at once.

        Raises
        ------
        ParamError
            For a ``vehicle.*`` change (each vehicle's come from its own parameters),
            or what :meth:`TerrainModel.update_parameters` refuses; no vehicle changes then.

        """
        own = sorted(k for k in changes if k.startswith('vehicle.'))
        if own:
            raise ParamError(
                f'{", ".join(own)} cannot change on a fleet: the vehicle.* values of each '
                'vehicle come from its vehicles.params_files entry; restart with new files'
            )
        models = list(self._models.values())
        before = [m.params for m in models]
        try:
            for m in models:
                m.update_parameters(changes)
        except ParamError:
            for m, p in zip(models, before):
                m.update_parameters({k: p.values[k] for k in changes if k in p.values})
            raise

    # --- saved states --------------------------------------------------------------------
    def begin_snapshot(self) -> PendingModelSnapshot:
        """Start a save of the soil and every vehicle's state (wheels ``<vehicle>/<wheel>``)."""
        bring_back_spilled(self._grid)
        parts = [m.model_part() for m in self._models.values()]
        first = parts[0]
        part = {
            'time_s': first['time_s'],
            'wheel_names': tuple(self.wheel_names),
            **{k: np.concatenate([p[k] for p in parts]) for k in _ROW_FIELDS},
        }
        return PendingModelSnapshot(self._grid.begin_snapshot(first['time_s']), part)

    def snapshot_state(self) -> SoilState:
        """Copy the soil and every vehicle's state at once."""
        return self.begin_snapshot().collect()

    def save_state(self, path: str | Path) -> None:
        """Write the soil and every vehicle's state atomically."""
        write_soil_state(self.snapshot_state(), path)

    def prepare_state(self, state: SoilState) -> PreparedState:
        """
        Check a saved state against this fleet and build its grid (touches nothing here).

        Raises
        ------
        SoilStateError
            For a state of another grid, or saved for other vehicles or wheels.

        """
        first = next(iter(self._models.values()))
        check_grid_signature(state, self._grid.signature)
        check_wheels(state, self.wheel_names, len(MECHANISMS))
        return first.prepare_grid(state)

    def swap_state(self, prepared: PreparedState) -> bool:
        """Put a prepared state in place for every vehicle (see TerrainModel.swap_state)."""
        model_state = True
        start = 0
        for m in self._models.values():
            rows = slice(start, start + len(m.wheel_names))
            start = rows.stop
            model_state = m.swap_state(prepared, rows)
        self._grid = prepared.grid
        return model_state

    def restore_state(self, state: SoilState) -> bool:
        """Put a saved state in place; on an error nothing changes."""
        return self.swap_state(self.prepare_state(state))

    def load_state(self, path: str | Path) -> bool:
        """Restore a state saved by :meth:`save_state` (read_soil_state, restore_state)."""
        return self.restore_state(read_soil_state(path))

    def step(
        self, dt_s: float, states: Mapping[str, WheelStates | None]
    ) -> dict[str, StepResult]:
        """
        Advance the soil by ``dt_s`` under every vehicle's wheels at once.

        Parameters
        ----------
        dt_s : float
            Step length, > 0 [s].
        states : Mapping of str to WheelStates or None
            Every vehicle's wheel states, by name (each in its model's wheel order);
            None for a vehicle without fresh inputs: it loads nothing and rests
            (:meth:`TerrainModel.rest`), its clock kept with the others'.

        Returns
        -------
        dict of str to StepResult
            One result per vehicle (its wheels or tracks, its totals and slide-out
            speed), in :attr:`names` order.

        Raises
        ------
        ModelError
            For missing or unknown vehicles, or a vehicle's step error (the message
            starts with the vehicle's name). The state is unchanged then: the soil is
            written and the vehicles' states kept only once every output is finite.

        """
        missing = [n for n in self._models if n not in states]
        unknown = [str(n) for n in states if n not in self._models]
        if missing or unknown:
            raise ModelError(
                f'fleet step needs the wheel states of {", ".join(self._models)}; '
                f'missing: {", ".join(missing) or "none"}, unknown: {", ".join(unknown) or "none"}'
            )
        models = {n: m for n, m in self._models.items() if states[n] is not None}
        if not models:
            raise ModelError("fleet step with no vehicle's wheel states: nothing to step")
        loads = [self._each(n, m.load_soil, dt_s, states[n]) for n, m in models.items()]
        compacted, update = compact(self._grid, loads)
        responses = [
            self._each(n, m.respond, ld, c)
            for (n, m), ld, c in zip(models.items(), loads, compacted)
        ]
        update.apply(self._grid)
        self._n_elements = update.n_elements
        done = {n: m.commit(r) for (n, m), r in zip(models.items(), responses)}
        # Far tiles spill, tiles ahead of every moving vehicle are allocated.
        self._first.keep_resident([states[n] for n in models])
        return {
            n: done[n] if n in done else m.rest(loads[0].dt_s) for n, m in self._models.items()
        }

    @staticmethod
    def _each(name: str, phase, *args):
        """Run one vehicle's phase, its errors prefixed with the vehicle's name."""
        try:
            return phase(*args)
        except ModelError as err:
            raise ModelError(f'vehicle {name!r}: {err}') from err
