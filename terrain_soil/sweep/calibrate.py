"""
Calibration: soil parameters fitted to measurements of a drive by weighted least squares.

The measured series (a CSV in the layout of ``wheels.csv``: ``time_s``, ``wheel`` and
any of ``sinkage_m``, ``power_w``, ``force_x_n``; :mod:`terrain_soil.sweep.measured`)
are compared with the model's series of the same drive,
evaluated exactly as ``terrain-soil-eval`` evaluates the bag
(:func:`~terrain_soil.sweep.runner.evaluate_case`) and interpolated linearly at the
measured times of each wheel. ``time_s`` counts from the bag's first input message,
as in ``wheels.csv``.

Each residual is divided by the scale of its quantity (the standard deviation of its
measured values, or 1.4826 times their median absolute deviation), so that a sinkage
in metres and a power in watts weigh alike. :func:`scipy.optimize.least_squares`
(trust-region reflective) minimises half the sum of their squares over the fitted
parameters, each divided by its schema default (its schema range where the default
is zero) and bounded by the schema's minimum and maximum. The Jacobian is taken by
forward differences; the perturbed evaluations of one Jacobian run in parallel as
Ray tasks, and so does every central evaluation.

The confidence intervals come from the local curvature: the covariance of the
estimates is ``s^2 (J^T J)^-1`` at the optimum, ``s^2`` the residual variance
``sum(r^2) / (m - n)``, and the intervals are Student-t intervals of that
covariance. Their correlation says which parameters the drive cannot tell apart.

References
----------
.. [1] Branch, M. A., Coleman, T. F. and Li, Y. (1999). A subspace, interior, and
   conjugate gradient method for large-scale bound-constrained minimization problems.
   SIAM Journal on Scientific Computing 21(1), 1-23.
.. [2] Bates, D. M. and Watts, D. G. (1988). Nonlinear Regression Analysis and Its
   Applications, ch. 2.3 (linear approximation inference regions). Wiley.

"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from pathlib import Path
import tempfile
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray
from terrain_soil.bag.errors import BagEvalError
from terrain_soil.core.params import ParamError, ParamSpec, SCHEMA, TerrainParams
from terrain_soil.sweep.errors import SweepError
from terrain_soil.sweep.measured import (
    CalibrationError,
    Measured,
    read_measured,
    residual_scales,
    series_at,
)
from terrain_soil.sweep.runner import case_params, evaluate_case

__all__ = [
    'CONFIDENCE',
    'CORRELATION_LIMIT',
    'Calibration',
    'CalibrationError',
    'Measured',
    'calibrate',
    'fit_specs',
    'indistinguishable_pairs',
    'read_measured',
    'residual_scales',
]

#: Coverage of the confidence intervals [-].
CONFIDENCE = 0.95
#: Estimates correlated beyond this cannot be told apart by the drive [-].
CORRELATION_LIMIT = 0.9
# Forward-difference step of the Jacobian in scaled parameters (values / default). The
# grid gives the response small steps: derivatives over 1e-6 to 1e-2 of a default differ
# by a few %, so 1e-3 is well inside the smooth part and far above rounding.
_JAC_STEP = 1e-3


# --- the fitted parameters ------------------------------------------------------------
def fit_specs(names: Sequence[str]) -> list[ParamSpec]:
    """
    Return the schema entries of the parameters to fit.

    Parameters
    ----------
    names : sequence of str
        Schema names, e.g. ``soil.preconsolidation_stress_kpa``.

    Returns
    -------
    list of ParamSpec

    Raises
    ------
    CalibrationError
        For no name, an unknown or repeated name, or a parameter that is not a
        bounded number.

    """
    by_name = {s.name: s for s in SCHEMA}
    if not names:
        raise CalibrationError('--fit names no parameter; give at least one schema name')
    specs = []
    for name in names:
        spec = by_name.get(name)
        if spec is None:
            raise CalibrationError(
                f'unknown parameter {name!r} in --fit; the known ones are listed by '
                '`python -m terrain_soil.core.params --markdown`'
            )
        if spec.value_type != 'double' or spec.min_value is None or spec.max_value is None:
            raise CalibrationError(
                f'{name} is a {spec.value_type}, not a bounded number; only such parameters '
                'can be fitted'
            )
        if spec in specs:
            raise CalibrationError(f'{name} is named twice in --fit')
        specs.append(spec)
    return specs


def _unit_of(spec: ParamSpec) -> float:
    """Return the value that is 1 in the scaled parameter space: the default or the range."""
    default = float(spec.default)
    return abs(default) if default != 0.0 else float(spec.max_value - spec.min_value)


def _evaluate(
    bag: Path,
    base: TerrainParams,
    names: tuple[str, ...],
    values: tuple[float, ...],
    time_s: NDArray,
    wheel_index: NDArray,
    quantities: tuple[str, ...],
    rate_hz: float | None,
) -> tuple[dict[str, NDArray] | None, str]:
    """
    Evaluate the drive with some parameter values: the body of one Ray task.

    Returns
    -------
    (dict or None, str)
        Quantity -> model series at the measured times and '', or None and the
        one-line reason the evaluation was refused (returned, not raised, so that it
        crosses the Ray boundary without a traceback).

    """
    try:
        params = case_params(base, dict(zip(names, values)))
        with tempfile.TemporaryDirectory(prefix='terrain-soil-calibrate-') as tmp:
            result = evaluate_case(bag, params, out_dir=Path(tmp), rate_hz=rate_hz)
        return series_at(result.log, time_s, wheel_index, quantities), ''
    except (ParamError, BagEvalError, SweepError) as err:
        return None, str(err)


@dataclass
class _Problem:
    """Everything the evaluations share, and the bookkeeping of the fit."""

    bag: Path
    base: TerrainParams
    specs: list[ParamSpec]
    measured: Measured
    scales: dict[str, float]
    rate_hz: float | None
    ray: Any | None
    evaluations: int = 0
    cache: dict[bytes, dict[str, NDArray]] = field(default_factory=dict)
    _task: Any = None
    _shared: tuple[Any, Any] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """Return the fitted parameters' names."""
        return tuple(s.name for s in self.specs)

    @property
    def units(self) -> NDArray:
        """Return the value of each parameter that is 1 in the scaled space."""
        return np.array([_unit_of(s) for s in self.specs])

    def values_of(self, x: NDArray) -> tuple[float, ...]:
        """Return the parameter values (units of their names) of a scaled point."""
        return tuple(float(v) for v in np.asarray(x) * self.units)

    def series(self, xs: Sequence[NDArray]) -> list[dict[str, NDArray]]:
        """Return the model series at scaled points, evaluating the new ones together."""
        todo = {}
        for x in xs:
            key = np.asarray(x, dtype=float).tobytes()
            if key not in self.cache and key not in todo:
                todo[key] = np.asarray(x, dtype=float)
        args = (
            self.bag,
            self.base,
            self.names,
            self.measured.time_s,
            self.measured.wheel_index,
            self.measured.quantities,
            self.rate_hz,
        )
        if self.ray is None:
            outcomes = [_evaluate(*args[:3], self.values_of(x), *args[3:]) for x in todo.values()]
        else:
            if self._task is None:
                self._task = self.ray.remote(num_cpus=1)(_evaluate)
                self._shared = (self.ray.put(args[3]), self.ray.put(args[4]))
            refs = [
                self._task.remote(*args[:3], self.values_of(x), *self._shared, *args[5:])
                for x in todo.values()
            ]
            try:
                outcomes = self.ray.get(refs)
            except self.ray.exceptions.RayError as err:
                first = (str(err).strip().splitlines() or [type(err).__name__])[-1]
                raise CalibrationError(f'a Ray task of the fit failed: {first}') from err
        for (key, x), (series, reason) in zip(todo.items(), outcomes):
            if series is None:
                raise CalibrationError(reason)
            bad = [q for q, y in series.items() if not np.all(np.isfinite(y))]
            if bad:
                shown = ', '.join(f'{n} = {v:g}' for n, v in zip(self.names, self.values_of(x)))
                raise CalibrationError(
                    f'the model gives non-finite {", ".join(bad)} at {shown}; fit fewer '
                    'parameters or start nearer'
                )
            self.cache[key] = series
        self.evaluations += len(todo)
        return [self.cache[np.asarray(x, dtype=float).tobytes()] for x in xs]

    def residuals(self, series: dict[str, NDArray]) -> NDArray:
        """Return the model minus the measured series over the scale, quantity by quantity."""
        return np.concatenate(
            [(series[q] - y) / self.scales[q] for q, y in self.measured.values.items()]
        )

    def fun(self, x: NDArray) -> NDArray:
        """Return the scaled residuals at a scaled point (one evaluation)."""
        return self.residuals(self.series([x])[0])

    def jac(self, x: NDArray, lower: NDArray, upper: NDArray) -> NDArray:
        """Return the forward-difference Jacobian at a scaled point, its columns in parallel."""
        x = np.asarray(x, dtype=float)
        steps = _JAC_STEP * np.maximum(1.0, np.abs(x))
        # Step backwards where a forward step would leave the bounds.
        steps = np.where(x + steps > upper, -steps, steps)
        points = [x]
        for i, h in enumerate(steps):
            shifted = x.copy()
            shifted[i] = x[i] + h
            points.append(shifted)
        center, *columns = (self.residuals(s) for s in self.series(points))
        # The true step, as rounding in x + h makes it.
        true_steps = [p[i] - x[i] for i, p in enumerate(points[1:])]
        return np.column_stack([(c - center) / h for c, h in zip(columns, true_steps)])


# --- the fit --------------------------------------------------------------------------
@dataclass
class Calibration:
    """
    The result of :func:`calibrate`.

    Attributes
    ----------
    names : list of str
        The fitted parameters.
    start, values : dict
        Name -> start value and fitted value, in the units of the names.
    standard_errors : dict
        Name -> standard error of the estimate; None where the drive does not
        determine it.
    intervals : dict
        Name -> ``[low, high]``, the :data:`CONFIDENCE` interval; None where the
        drive does not determine the parameter.
    correlation : ndarray
        Correlation matrix of the estimates, in ``names`` order (NaN where undetermined).
    cost, start_cost : float
        Half the sum of the squared scaled residuals at the optimum and at the start [-].
    residual_variance : float
        ``s^2 = sum(r^2) / (m - n)`` of the scaled residuals at the optimum [-].
    rows, dof : int
        Scaled residuals ``m`` and degrees of freedom ``m - n``.
    evaluations : int
        Evaluations of the drive.
    scales : dict
        Quantity -> residual scale, in the unit of the quantity.
    scale_method : str
        Key of :data:`SCALE_METHODS`.
    start_series, fitted_series : dict
        Quantity -> model value at each measured row, at the start and at the optimum.
    success : bool
        Whether the optimizer met a convergence test.
    message : str
        The optimizer's status message.
    notes : list of str
        What the fit could not determine.

    """

    names: list[str]
    start: dict[str, float]
    values: dict[str, float]
    standard_errors: dict[str, float | None]
    intervals: dict[str, list[float] | None]
    correlation: NDArray
    cost: float
    start_cost: float
    residual_variance: float
    rows: int
    dof: int
    evaluations: int
    scales: dict[str, float]
    scale_method: str
    start_series: dict[str, NDArray]
    fitted_series: dict[str, NDArray]
    success: bool
    message: str
    notes: list[str]


def indistinguishable_pairs(
    names: Sequence[str], correlation: NDArray, *, limit: float = CORRELATION_LIMIT
) -> list[tuple[str, str, float]]:
    """
    Return the pairs of estimates correlated beyond a limit.

    Parameters
    ----------
    names : sequence of str
        Parameter names, in the order of ``correlation``.
    correlation : ndarray
        Correlation matrix of the estimates [-].
    limit : float, default 0.9
        Pairs with ``|correlation|`` above it are returned [-].

    Returns
    -------
    list of (str, str, float)
        ``(name_a, name_b, correlation)``; the drive cannot tell these apart.

    """
    pairs = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            r = float(correlation[i, j])
            if math.isfinite(r) and abs(r) > limit:
                pairs.append((names[i], names[j], r))
    return pairs


def _covariance(jac: NDArray, dof: int, s2: float) -> tuple[NDArray, list[int], bool]:
    """
    Return ``s^2 (J^T J)^-1`` in scaled parameters, the blind columns and whether it is singular.

    A column of zeros (a parameter the measured series do not depend on) gets an
    infinite variance; so does every column when ``J^T J`` of the others is singular
    (the third value) or there are no degrees of freedom.
    """
    n = jac.shape[1]
    cov = np.full((n, n), np.nan)
    np.fill_diagonal(cov, np.inf)
    norms = np.linalg.norm(jac, axis=0)
    live = [i for i in range(n) if norms[i] > 0.0]
    blind = [i for i in range(n) if i not in live]
    if not live:
        return cov, blind, False
    j = jac[:, live] / norms[live]
    jtj = j.T @ j
    if dof <= 0 or np.linalg.cond(jtj) > 1e12:
        return cov, blind, True
    inner = s2 * np.linalg.inv(jtj) / np.outer(norms[live], norms[live])
    cov[np.ix_(live, live)] = inner
    return cov, blind, False


def calibrate(
    bag: str | Path,
    base: TerrainParams,
    measured: Measured,
    names: Sequence[str],
    *,
    ray: Any | None = None,
    rate_hz: float | None = None,
    scale_method: str = 'std',
    max_iterations: int = 50,
    progress: TextIO | None = None,
) -> Calibration:
    """
    Fit parameters to measured series of a drive by weighted least squares.

    Parameters
    ----------
    bag : str or Path
        rosbag2 folder of the drive (its inputs: joint states, odometry).
    base : TerrainParams
        The parameters; the fitted ones start from their values here.
    measured : Measured
        From :func:`read_measured` with ``base.wheel_names``.
    names : sequence of str
        Schema names of the parameters to fit (numbers with a range).
    ray : module, optional
        The ``ray`` module of a running session
        (:func:`~terrain_soil.sweep.runner.start_ray`): every evaluation runs as a
        Ray task, a Jacobian's in parallel. Evaluated in this process when None.
    rate_hz : float, optional
        Model step rate; ``update_rate_hz`` of the parameters when omitted [Hz].
    scale_method : {"std", "mad"}
        Residual scale of each quantity (:func:`residual_scales`).
    max_iterations : int, default 50
        Largest number of central evaluations of the optimizer.
    progress : TextIO, optional
        Stream for one line per central evaluation (cost and values).

    Returns
    -------
    Calibration

    Raises
    ------
    CalibrationError
        For a fit name, measured CSV or drive it cannot use, or parameter values the
        schema refuses.

    """
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    specs = fit_specs(names)
    if max_iterations < 1:
        raise CalibrationError(f'--max-iterations must be positive, got {max_iterations}')
    # Absolute, since Ray workers need not share this process's working directory.
    problem = _Problem(
        Path(bag).resolve(),
        base,
        specs,
        measured,
        residual_scales(measured, method=scale_method),
        rate_hz,
        ray,
    )
    units = problem.units
    lower = np.array([s.min_value for s in specs]) / units
    upper = np.array([s.max_value for s in specs]) / units
    x0 = np.array([float(base[s.name]) for s in specs]) / units
    start_series = problem.series([x0])[0]
    start_cost = 0.5 * float(np.sum(problem.residuals(start_series) ** 2))

    def fun(x: NDArray) -> NDArray:
        r = problem.fun(x)
        if progress is not None:
            shown = ', '.join(
                f'{n} = {v:.6g}' for n, v in zip(problem.names, problem.values_of(x))
            )
            progress.write(f'cost {0.5 * float(r @ r):.6g}: {shown}\n')
            progress.flush()
        return r

    def jac(x: NDArray) -> NDArray:
        return problem.jac(x, lower, upper)

    result = least_squares(
        fun,
        x0,
        jac=jac,
        bounds=(lower, upper),
        method='trf',
        x_scale=1.0,
        xtol=1e-6,
        ftol=1e-8,
        gtol=1e-8,
        max_nfev=max_iterations,
    )
    x = np.asarray(result.x, dtype=float)
    r = problem.fun(x)
    jacobian = problem.jac(x, lower, upper)
    m, n = len(r), len(specs)
    dof = m - n
    s2 = float(r @ r) / dof if dof > 0 else math.nan
    cov_x, blind, singular = _covariance(jacobian, dof, s2)
    cov = cov_x * np.outer(units, units)
    sd = np.sqrt(np.diag(cov))
    with np.errstate(invalid='ignore', divide='ignore'):
        correlation = cov / np.outer(sd, sd)
    correlation[~np.isfinite(correlation)] = np.nan
    for i in range(n):
        if math.isfinite(sd[i]):
            correlation[i, i] = 1.0
    quantile = float(student_t.ppf(0.5 + 0.5 * CONFIDENCE, dof)) if dof > 0 else math.nan
    values = problem.values_of(x)
    notes = [
        f'{problem.names[i]} does not change the measured series of this drive' for i in blind
    ]
    if singular:
        notes.append(
            'J^T J is singular at the optimum: the measured series do not determine the '
            'fitted parameters together; fit fewer of them or measure more'
        )
    for i, spec in enumerate(specs):
        for bound, word in ((lower[i], 'minimum'), (upper[i], 'maximum')):
            if abs(x[i] - bound) <= 1e-6 * max(abs(bound), 1e-6):
                notes.append(
                    f'{spec.name} ended at its schema {word} {bound * units[i]:g}; its interval '
                    'describes the curvature there only'
                )
    intervals: dict[str, list[float] | None] = {}
    errors: dict[str, float | None] = {}
    for i, name in enumerate(problem.names):
        if math.isfinite(sd[i]):
            errors[name] = float(sd[i])
            intervals[name] = [
                float(values[i] - quantile * sd[i]),
                float(values[i] + quantile * sd[i]),
            ]
        else:
            errors[name] = None
            intervals[name] = None
    return Calibration(
        names=list(problem.names),
        start=dict(zip(problem.names, problem.values_of(x0))),
        values=dict(zip(problem.names, values)),
        standard_errors=errors,
        intervals=intervals,
        correlation=correlation,
        cost=0.5 * float(r @ r),
        start_cost=start_cost,
        residual_variance=s2,
        rows=m,
        dof=dof,
        evaluations=problem.evaluations,
        scales=problem.scales,
        scale_method=scale_method,
        start_series=start_series,
        fitted_series=problem.series([x])[0],
        success=bool(result.success),
        message=str(result.message),
        notes=notes,
    )
