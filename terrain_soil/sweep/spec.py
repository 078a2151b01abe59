"""
The sweep spec (``terrain-soil-sweep SPEC.yaml``): drives, base parameters, axes, cases.

A spec is a YAML mapping::

    scenario: figure_eight        # or  bag: path/to/bag, or a list of either, or both
    params: stryker_cl.yaml       # base parameters file (relative to the spec)
    set:                          # optional: values for every case (no column)
      grid.resolution_m: 0.1
    grid:                         # optional: every combination of these values
      soil.saturation_pct: [30.0, 70.0]
      soil.cohesion_kpa: [15.0, 27.4]
    samples:                      # optional: seeded uniform draws (Monte Carlo)
      n: 20
      seed: 1
      ranges:
        soil.friction_angle_deg: [20.0, 35.0]
    keep: summary                 # per-case outputs: summary | csv | all
    rate_hz: 50.0                 # optional: model step rate, as --rate-hz [Hz]
    duration_s: 3.0               # optional: cut the scenarios after this long [s]
    scenario_rate_hz: 50.0        # optional: message rate of the scenario bags [Hz]

Every parameter is named as in :data:`terrain_soil.core.params.SCHEMA` and checked
by the schema. :meth:`SweepSpec.cases` expands the drives x grid x samples into
an ordered list of :class:`Case`, each with a ``case_id`` that hashes its drive,
its values and the base parameters, so a rerun finds the cases already done.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from terrain_soil.core.params import ParamError, SCHEMA, TerrainParams
from terrain_soil.demo.scenarios import get_scenario, ScenarioError
from terrain_soil.sweep.errors import SweepError
import yaml

__all__ = ['KEEP_CHOICES', 'Case', 'Drive', 'SweepSpec', 'load_spec', 'parse_spec']

#: Values of ``keep``: per-case summary.json; and wheels.csv; and every evaluator output.
KEEP_CHOICES = ('summary', 'csv', 'all')

_KEYS = (
    'bag',
    'scenario',
    'params',
    'set',
    'grid',
    'samples',
    'keep',
    'rate_hz',
    'duration_s',
    'scenario_rate_hz',
)
_SAMPLE_KEYS = ('n', 'seed', 'ranges')
_SCHEMA_TYPES = {spec.name: spec.value_type for spec in SCHEMA}


@dataclass(frozen=True)
class Drive:
    """
    One drive of a sweep: a recorded bag or a demo scenario.

    Attributes
    ----------
    kind : str
        ``bag`` or ``scenario``.
    name : str
        The bag path as the spec writes it, or the scenario name.
    path : Path or None
        The bag folder (resolved against the spec's folder); None for a scenario.

    """

    kind: str
    name: str
    path: Path | None = None

    @property
    def label(self) -> str:
        """Return the drive as the ``drive`` column writes it (``scenario:figure_eight``)."""
        return f'{self.kind}:{self.name}'


@dataclass(frozen=True)
class Case:
    """
    One evaluation of a sweep.

    Attributes
    ----------
    index : int
        Position in the sweep (the row order of the results).
    case_id : str
        Stable hash of the drive, the values and the base parameters.
    drive : Drive
        What is driven.
    values : dict
        Schema name -> value of the varied parameters, in their schema type.

    """

    index: int
    case_id: str
    drive: Drive
    values: dict[str, Any]


@dataclass(frozen=True)
class SweepSpec:
    """
    A validated sweep spec; see the module docstring for the YAML keys.

    Attributes
    ----------
    drives : tuple of Drive
        Bags and scenarios, in spec order.
    params_path : Path or None
        Base parameters file; the schema defaults when None.
    base : TerrainParams
        Base parameters with ``set`` applied.
    grid : dict
        Name -> list of values; every combination is a case.
    samples : int
        Number of random draws per grid point (0 for none).
    seed : int
        Seed of the draws.
    ranges : dict
        Name -> (low, high) of the draws.
    keep : str
        One of :data:`KEEP_CHOICES`.
    rate_hz : float or None
        Model step rate [Hz]; the parameters' ``update_rate_hz`` when None.
    duration_s : float or None
        Cut of the scenarios [s]; the whole scenario when None.
    scenario_rate_hz : float
        Message rate of the scenario bags [Hz].

    """

    drives: tuple[Drive, ...]
    params_path: Path | None
    base: TerrainParams
    grid: dict[str, list[Any]] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    keep: str = 'summary'
    rate_hz: float | None = None
    duration_s: float | None = None
    scenario_rate_hz: float = 50.0

    @property
    def axes(self) -> list[str]:
        """Return the varied parameter names: the grid's, then the samples'."""
        return list(self.grid) + list(self.ranges)

    def fingerprint(self) -> str:
        """Return a hash of what every case shares: base parameters and rates."""
        shared = {
            'base': dict(sorted(self.base.values.items())),
            'rate_hz': self.rate_hz,
            'duration_s': self.duration_s,
            'scenario_rate_hz': self.scenario_rate_hz,
        }
        return _digest(shared)

    def cases(self) -> list[Case]:
        """
        Expand the drives, grid and samples into the ordered list of cases.

        The order is drive, then the grid (last axis fastest), then the draws; the
        draws are the same for every drive and grid point (one seeded generator).

        Returns
        -------
        list of Case

        """
        names = list(self.grid)
        points = [dict(zip(names, combo)) for combo in itertools.product(*self.grid.values())]
        draws = self._draws()
        shared = self.fingerprint()
        out: list[Case] = []
        for drive in self.drives:
            for point in points:
                for draw in draws:
                    values = {**point, **draw}
                    key = {'drive': drive.label, 'values': values, 'shared': shared}
                    out.append(Case(len(out), _digest(key)[:16], drive, values))
        return out

    def _draws(self) -> list[dict[str, Any]]:
        if not self.ranges:
            return [{}]
        rng = np.random.default_rng(self.seed)
        draws = []
        for _ in range(self.samples):
            draw: dict[str, Any] = {}
            for name, (low, high) in self.ranges.items():
                if _SCHEMA_TYPES[name] == 'integer':
                    draw[name] = int(rng.integers(int(low), int(high), endpoint=True))
                else:
                    draw[name] = float(rng.uniform(low, high))
            draws.append(draw)
        return draws


def _digest(value: Any) -> str:
    text = json.dumps(value, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()


def _positive(key: str, value: Any) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SweepError(f'{key}: expected a number, got {value!r}')
    if not (math.isfinite(value) and value > 0.0):
        raise SweepError(f'{key}: must be a positive number, got {value!r}')
    return float(value)


def _names(key: str, value: Any) -> list[str]:
    items = value if isinstance(value, list) else [value]
    if not items or not all(isinstance(v, str) and v for v in items):
        raise SweepError(f'{key}: expected a name or a list of names, got {value!r}')
    return items


def _drives(tree: Mapping[str, Any], root: Path) -> tuple[Drive, ...]:
    drives: list[Drive] = []
    for name in _names('bag', tree['bag']) if 'bag' in tree else []:
        path = Path(name) if Path(name).is_absolute() else root / name
        if not path.is_dir():
            raise SweepError(f'bag: {name} is not a folder (resolved to {path})')
        drives.append(Drive('bag', name, path))
    for name in _names('scenario', tree['scenario']) if 'scenario' in tree else []:
        try:
            get_scenario(name)
        except ScenarioError as err:
            raise SweepError(f'scenario: {err}') from err
        drives.append(Drive('scenario', name))
    if not drives:
        raise SweepError('the spec names no drive; give bag: PATH or scenario: NAME')
    labels = [d.label for d in drives]
    if len(set(labels)) != len(labels):
        raise SweepError(f'a drive is named twice: {", ".join(labels)}')
    return tuple(drives)


def _check_value(key: str, base: TerrainParams, name: str, value: Any) -> Any:
    """Return one value in its schema type, checked against the base parameters."""
    if name not in _SCHEMA_TYPES:
        raise SweepError(
            f'{key}: unknown parameter {name!r}; the known ones are listed by '
            '`python -m terrain_soil.core.params --markdown`'
        )
    try:
        return base.replace({name: value})[name]
    except ParamError as err:
        raise SweepError(f'{key}: {err}') from err


def _mapping(key: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SweepError(f'{key}: expected a mapping of parameter names, got {value!r}')
    return value


def _grid(tree: Mapping[str, Any], base: TerrainParams) -> dict[str, list[Any]]:
    grid: dict[str, list[Any]] = {}
    for name, values in _mapping('grid', tree.get('grid') or {}).items():
        key = f'grid.{name}'
        if not isinstance(values, list) or not values:
            raise SweepError(f'{key}: expected a non-empty list of values, got {values!r}')
        checked = [_check_value(key, base, name, v) for v in values]
        if len({json.dumps(v) for v in checked}) != len(checked):
            raise SweepError(f'{key}: a value is listed twice: {values!r}')
        grid[name] = checked
    return grid


def _samples(
    tree: Mapping[str, Any], base: TerrainParams, grid: Mapping[str, Any]
) -> tuple[int, int, dict[str, tuple[float, float]]]:
    if 'samples' not in tree:
        return 0, 0, {}
    samples = tree['samples']
    if not isinstance(samples, Mapping):
        raise SweepError(f'samples: expected a mapping with n, seed and ranges, got {samples!r}')
    for key in samples:
        if key not in _SAMPLE_KEYS:
            raise SweepError(f'samples.{key}: unknown key; the keys are {", ".join(_SAMPLE_KEYS)}')
    for key in _SAMPLE_KEYS:
        if key not in samples:
            raise SweepError(f'samples.{key}: missing')
    n, seed = samples['n'], samples['seed']
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f'samples.n: expected a positive integer, got {n!r}')
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f'samples.seed: expected a non-negative integer, got {seed!r}')
    ranges: dict[str, tuple[float, float]] = {}
    for name, bounds in _mapping('samples.ranges', samples['ranges']).items():
        key = f'samples.ranges.{name}'
        if name in grid:
            raise SweepError(f'{key}: {name} is on the grid too; vary it in one place')
        if name in _SCHEMA_TYPES and _SCHEMA_TYPES[name] not in ('double', 'integer'):
            raise SweepError(
                f'{key}: only numbers can be drawn; {name} is a {_SCHEMA_TYPES[name]}'
            )
        if not (isinstance(bounds, list) and len(bounds) == 2):
            raise SweepError(f'{key}: expected [low, high], got {bounds!r}')
        low, high = (_check_value(key, base, name, b) for b in bounds)
        if not low < high:
            raise SweepError(f'{key}: low must be below high, got {bounds!r}')
        ranges[name] = (low, high)
    if not ranges:
        raise SweepError('samples.ranges: give at least one parameter with [low, high]')
    return n, seed, ranges


def parse_spec(tree: Any, *, root: Path) -> SweepSpec:
    """
    Validate a spec mapping (parsed YAML) and return the :class:`SweepSpec`.

    Parameters
    ----------
    tree : Any
        The parsed YAML.
    root : Path
        Folder that relative paths (``bag``, ``params``) are relative to.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepError
        For an unknown or missing key, an unknown parameter or a bad value; the
        one-line message names the key.

    """
    if not isinstance(tree, Mapping):
        raise SweepError('the spec must be a YAML mapping (bag or scenario, params, grid ...)')
    for key in tree:
        if key not in _KEYS:
            raise SweepError(f'{key}: unknown key; the keys are {", ".join(_KEYS)}')
    drives = _drives(tree, root)
    params_path: Path | None = None
    try:
        if tree.get('params') is None:
            base = TerrainParams.from_mapping({})
        else:
            if not isinstance(tree['params'], str):
                raise SweepError(f'params: expected a file name, got {tree["params"]!r}')
            params_path = Path(tree['params'])
            params_path = params_path if params_path.is_absolute() else root / params_path
            base = TerrainParams.from_yaml(params_path)
    except ParamError as err:
        raise SweepError(f'params: {err}') from err
    fixed = dict(_mapping('set', tree.get('set') or {}))
    for name, value in fixed.items():
        _check_value(f'set.{name}', base, name, value)
    try:
        base = base.replace(fixed)
    except ParamError as err:
        raise SweepError(f'set: {err}') from err
    grid = _grid(tree, base)
    n, seed, ranges = _samples(tree, base, grid)
    for name in list(grid) + list(ranges):
        if name in fixed:
            raise SweepError(f'set.{name}: {name} is varied too; fix it or vary it')
    keep = tree.get('keep', 'summary')
    if keep not in KEEP_CHOICES:
        raise SweepError(f'keep: expected one of {", ".join(KEEP_CHOICES)}, got {keep!r}')
    scenario_rate = _positive('scenario_rate_hz', tree.get('scenario_rate_hz', 50.0))
    return SweepSpec(
        drives=drives,
        params_path=params_path,
        base=base,
        grid=grid,
        samples=n,
        seed=seed,
        ranges=ranges,
        keep=keep,
        rate_hz=_positive('rate_hz', tree.get('rate_hz')),
        duration_s=_positive('duration_s', tree.get('duration_s')),
        scenario_rate_hz=scenario_rate if scenario_rate is not None else 50.0,
    )


def load_spec(path: str | Path) -> SweepSpec:
    """
    Read a sweep spec file; relative paths in it are relative to its folder.

    Parameters
    ----------
    path : str or Path
        The YAML spec.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepError
        When the file is missing or not YAML, or for any refusal of :func:`parse_spec`.

    """
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except FileNotFoundError as err:
        raise SweepError(f'spec {path} does not exist') from err
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        reason = ' '.join(str(err).split())
        raise SweepError(f'spec {path} is not readable YAML: {reason}') from err
    try:
        return parse_spec(tree, root=path.resolve().parent)
    except SweepError as err:
        raise SweepError(f'{path}: {err}') from err
