"""
The result log of a run: every step's wheel table, vehicle row and pose, and what follows from it.

Filled from model steps (the evaluator) or from a node's snapshot and totals messages
(the demo, the tests), so that both reach the same CSV, summary and plots.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from terrain_soil.bridge.messages import decode_vehicle_totals, decode_wheel_snapshot
from terrain_soil.core.results import MECHANISMS, StepResult, VEHICLE_FIELDS, WHEEL_FIELDS

__all__ = [
    'POWER_FIELDS',
    'ResultLog',
    'field_of',
    'log_from_output_messages',
    'mechanism_energy_j',
    'path_length_m',
]

#: The wheel-table power fields of :data:`MECHANISMS`, in that order.
POWER_FIELDS = tuple(f'power_{m}_w' for m in MECHANISMS)
# A pose step longer than this is a jump (another pose source), not travelled distance.
_PATH_JUMP_M = 50.0


@dataclass
class ResultLog:
    """
    Every step's outputs, for the CSV, the summary and the plots.

    Rows are appended with :meth:`add` (from a StepResult) or :meth:`add_row`
    (from a node's snapshot messages); the arrays are built by :meth:`arrays`.
    """

    wheel_names: list[str]
    time_s: list[float] = field(default_factory=list)
    model_time_s: list[float] = field(default_factory=list)
    tables: list[NDArray] = field(default_factory=list)
    vehicle: list[NDArray] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    stale: list[bool] = field(default_factory=list)

    def add(
        self,
        time_s: float,
        result: StepResult,
        pose: tuple[float, float, float] | None,
        stale: bool,
    ) -> None:
        """Append one step of the model (time relative to the start) [s]."""
        self.add_row(
            time_s, result.time_s, result.wheel_table(), result.vehicle_row(), pose, stale
        )

    def add_row(
        self,
        time_s: float,
        model_time_s: float,
        table: NDArray,
        vehicle: NDArray,
        pose: tuple[float, float, float] | None,
        stale: bool,
    ) -> None:
        """Append one step given as a wheel table (WHEEL_FIELDS columns) and a vehicle row."""
        self.time_s.append(float(time_s))
        self.model_time_s.append(float(model_time_s))
        self.tables.append(np.asarray(table, dtype=np.float64))
        self.vehicle.append(np.asarray(vehicle, dtype=np.float64))
        self.x_m.append(math.nan if pose is None else float(pose[0]))
        self.y_m.append(math.nan if pose is None else float(pose[1]))
        self.stale.append(bool(stale))

    def __len__(self) -> int:
        return len(self.time_s)

    def arrays(self) -> dict[str, NDArray]:
        """
        Return the log as arrays, one row per step.

        ``time_s``, ``model_time_s``, ``x_m``, ``y_m``, ``stale`` (steps), ``table``
        (steps x wheels x fields) and ``vehicle`` (steps x VEHICLE_FIELDS).
        """
        n_wheels = len(self.wheel_names)
        return {
            'time_s': np.asarray(self.time_s, dtype=float),
            'model_time_s': np.asarray(self.model_time_s, dtype=float),
            'x_m': np.asarray(self.x_m, dtype=float),
            'y_m': np.asarray(self.y_m, dtype=float),
            'stale': np.asarray(self.stale, dtype=bool),
            'table': (
                np.stack(self.tables)
                if self.tables
                else np.zeros((0, n_wheels, len(WHEEL_FIELDS)))
            ),
            'vehicle': (
                np.stack(self.vehicle) if self.vehicle else np.zeros((0, len(VEHICLE_FIELDS)))
            ),
        }


def field_of(table: NDArray, name: str) -> NDArray:
    """One WHEEL_FIELDS column of a (steps x wheels x fields) table: steps x wheels."""
    return table[:, :, WHEEL_FIELDS.index(name)]


def mechanism_energy_j(log: ResultLog) -> NDArray:
    """
    Cumulative energy per step, wheel and mechanism (steps x wheels x MECHANISMS) [J].

    The model integrates each step's power over its step length; the step lengths
    are the increments of model time, which stands still on stale steps.
    """
    a = log.arrays()
    tau = a['model_time_s']
    dt = np.diff(np.concatenate(([0.0], tau)))
    # A model reset starts model time again from zero.
    dt = np.where(dt < 0.0, tau, dt)
    powers = np.stack([field_of(a['table'], f) for f in POWER_FIELDS], axis=-1)
    return np.cumsum(powers * dt[:, None, None], axis=0)


def path_length_m(x: NDArray, y: NDArray) -> float:
    """
    Distance along a path of positions ``x``, ``y`` [m].

    NaN positions are left out, and so is a step longer than 50 m: a jump (another
    pose source), not travelled distance.
    """
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 2:
        return 0.0
    step = np.hypot(np.diff(x[ok]), np.diff(y[ok]))
    return float(step[step < _PATH_JUMP_M].sum())


def log_from_output_messages(
    wheel_names: Sequence[str],
    snapshots: Sequence[tuple[int, Any]],
    totals: Sequence[tuple[int, Any]],
    *,
    start_ns: int | None = None,
    poses: Sequence[tuple[int, float, float]] = (),
) -> ResultLog:
    """
    Build a :class:`ResultLog` from a node's snapshot and vehicle-totals messages.

    Parameters
    ----------
    wheel_names : sequence of str
        Expected wheel order (checked against the snapshot's layout).
    snapshots, totals : sequence of (int, message)
        ``(receive time [ns], Float64MultiArray)`` in arrival order, one pair per tick.
    start_ns : int, optional
        Time zero of the log; the first snapshot's when omitted [ns].
    poses : sequence of (int, float, float)
        ``(time [ns], x [m], y [m])`` of the vehicle, in time order, for the path.

    Returns
    -------
    ResultLog
        Stale ticks (zero results) are recognised by their zero normal force.

    Raises
    ------
    LayoutError
        When a snapshot's layout does not match ``wheel_names`` and WHEEL_FIELDS, or a
        totals message's VEHICLE_FIELDS.

    """
    log = ResultLog(list(wheel_names))
    if not snapshots:
        return log
    t0 = snapshots[0][0] if start_ns is None else start_ns
    pose_t = np.array([p[0] for p in poses], dtype=np.int64)
    fz = WHEEL_FIELDS.index('force_z_n')
    for (t_ns, snap), (_, tot) in zip(snapshots, totals):
        model_time_s, table = decode_wheel_snapshot(snap, wheel_names)
        pose = None
        if len(pose_t):
            k = int(np.searchsorted(pose_t, t_ns, side='right')) - 1
            if k >= 0:
                pose = (poses[k][1], poses[k][2], 0.0)
        log.add_row(
            (t_ns - t0) * 1e-9,
            model_time_s,
            table,
            decode_vehicle_totals(tot)[1],
            pose,
            bool(np.all(table[:, fz] == 0.0)),
        )
    return log
