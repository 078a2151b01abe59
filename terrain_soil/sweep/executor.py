"""
Run one function over a list of tasks, in this process or as Ray tasks.

The part of the sweep engine that is not about bags, shared by
:func:`terrain_soil.sweep.engine.run_sweep` (one task per case) and
``terrain-soil-paper`` (one task per speed, saturation, speed of the lateral
bulldozing, and speed or friction angle of the longitudinal power).
:func:`run_tasks` calls ``function(**task)`` for each task, serially in this
process or as Ray tasks (one CPU each, never retried) on the session
:func:`terrain_soil.sweep.runner.start_ray` starts or joins, reports each result
as it arrives, and returns them all in task order. A task that raises is
reported as a :class:`TaskFailure`, not raised; Ctrl-C cancels the outstanding
Ray tasks and is raised again. Ray is imported only when tasks run on it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ['TaskFailure', 'run_tasks']

# How long to wait for a Ray task to finish before looking again (lets Ctrl-C in) [s].
_WAIT_S = 0.5


@dataclass(frozen=True)
class TaskFailure:
    """
    A task that raised instead of returning.

    Attributes
    ----------
    error : Exception
        What it raised; on Ray, the error ``ray.get`` raised, which carries the
        task's traceback and, for an exception of the task, is also an instance
        of its class (:attr:`cause` is the task's own exception).

    """

    error: Exception

    @property
    def cause(self) -> BaseException:
        """Return the task's own error: the one Ray's ``RayTaskError`` wraps, else ``error``."""
        cause = getattr(self.error, 'cause', None)
        return cause if isinstance(cause, BaseException) else self.error

    @property
    def reason(self) -> str:
        """Return the task's own error in one line, without a traceback."""
        text = ' '.join(str(self.cause).split())
        return f'{type(self.cause).__name__}: {text}' if text else type(self.cause).__name__


def run_tasks(
    function: Callable[..., Any],
    tasks: Sequence[Mapping[str, Any]],
    *,
    serial: bool,
    address: str | None = None,
    workers: int | None = None,
    on_result: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """
    Run ``function(**task)`` for each task, in this process or as Ray tasks.

    On Ray each task is one remote call of ``function`` (``num_cpus=1``,
    ``max_retries=0``: a failed task is reported, not repeated), so ``function``
    must be importable by name (defined at module level) and the task values and
    its result picklable. No Ray session is started when ``tasks`` is empty.

    Parameters
    ----------
    function : callable
        Called with each task's items as keyword arguments.
    tasks : sequence of Mapping
        Keyword arguments of each call, in order.
    serial : bool
        Run the tasks one after another in this process, without Ray.
    address : str, optional
        Ray cluster address; a local Ray session on 127.0.0.1 when None.
    workers : int, optional
        Parallel tasks (CPUs) of a local Ray session; all cores when None.
    on_result : callable, optional
        Called as ``on_result(index, result)`` as each task finishes (in task order
        when serial, in order of completion on Ray), with the index into ``tasks``
        and the task's return value, or a :class:`TaskFailure` when it raised.

    Returns
    -------
    list
        The result (or :class:`TaskFailure`) of each task, in task order.

    Raises
    ------
    SweepError
        When Ray is not installed or cannot start, or ``workers`` is not positive.
    KeyboardInterrupt
        On Ctrl-C, after the outstanding Ray tasks are cancelled.

    """
    results: list[Any] = [None] * len(tasks)

    def report(index: int, result: Any) -> None:
        results[index] = result
        if on_result is not None:
            on_result(index, result)

    if serial:
        for index, task in enumerate(tasks):
            try:
                result = function(**task)
            except Exception as err:  # noqa: BLE001 - a failed task is reported, not raised
                result = TaskFailure(err)
            report(index, result)
    elif tasks:
        _run_on_ray(function, tasks, report, address=address, workers=workers)
    return results


def _run_on_ray(
    function: Callable[..., Any],
    tasks: Sequence[Mapping[str, Any]],
    report: Callable[[int, Any], None],
    *,
    address: str | None,
    workers: int | None,
) -> None:
    """Run the tasks as Ray tasks and report each as it finishes; Ctrl-C cancels the rest."""
    # Imported here: the runner loads the bag evaluator, which serial callers do not need.
    from terrain_soil.sweep.runner import start_ray

    ray = start_ray(address, workers)
    remote = ray.remote(num_cpus=1, max_retries=0)(function)
    pending = {remote.remote(**task): index for index, task in enumerate(tasks)}
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1, timeout=_WAIT_S)
            for ref in done:
                index = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as err:  # noqa: BLE001 - a crashed worker fails its task only
                    result = TaskFailure(err)
                report(index, result)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
