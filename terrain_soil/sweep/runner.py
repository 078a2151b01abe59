"""
One case of a sweep, run exactly as ``terrain-soil-eval`` runs it, and the Ray session.

The sweep engine and the calibration share these functions: :func:`case_params`
applies a case's values to the base parameters (the schema validates them),
:func:`evaluate_case` is the code path of ``terrain-soil-eval``
(:func:`terrain_soil.bag.evaluate.evaluate_bag` with the arguments
:mod:`terrain_soil.bag.cli` passes), :func:`scenario_bag` writes a demo scenario's
input bag once into a cache folder, and :func:`start_ray` starts (or joins) Ray
with nothing reaching beyond this machine unless a cluster address is given.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
import hashlib
import json
import logging
import os
from pathlib import Path
import shutil
from types import ModuleType
from typing import Any, TextIO

from terrain_soil.bag.evaluate import EvalResult, evaluate_bag
from terrain_soil.bag.writer import write_input_bag
from terrain_soil.core.params import TerrainParams
from terrain_soil.demo.scenarios import get_scenario, run_scenario
from terrain_soil.sweep.errors import INSTALL_HINT, SweepError

__all__ = ['case_params', 'evaluate_case', 'scenario_bag', 'start_ray']

#: The only address a local Ray session uses.
LOOPBACK = '127.0.0.1'


def case_params(base: TerrainParams, values: Mapping[str, Any]) -> TerrainParams:
    """
    Return the base parameters with one case's values applied, validated by the schema.

    Parameters
    ----------
    base : TerrainParams
        Parameters of the sweep (its ``params`` file).
    values : Mapping
        Schema name -> value of the case, in the units the names carry.

    Returns
    -------
    TerrainParams

    Raises
    ------
    ParamError
        For an unknown name, a wrong type, a value out of range or an inconsistent
        combination; the message names the parameter.

    """
    return base.replace(dict(values))


def evaluate_case(
    bag: Path,
    params: TerrainParams,
    *,
    out_dir: Path,
    rate_hz: float | None = None,
    plots: bool = False,
    joint_topic: str | None = None,
    odom_topic: str | None = None,
    pose_topic: str | None = None,
    progress: TextIO | None = None,
) -> EvalResult:
    """
    Run one evaluation exactly as ``terrain-soil-eval`` runs it.

    The same call as :func:`terrain_soil.bag.cli.main` makes, so a case's
    ``summary.json`` equals the command's to the last digit.

    Parameters
    ----------
    bag : Path
        rosbag2 folder of the drive.
    params : TerrainParams
        Parameters of the case.
    out_dir : Path
        Output folder of the case (created): ``outputs/``, ``wheels.csv``,
        ``summary.json`` and, with ``plots``, the PNG figures.
    rate_hz : float, optional
        Model step rate in bag time; the parameters' ``update_rate_hz`` when omitted [Hz].
    plots : bool, default False
        Draw the PNG figures (``terrain-soil-eval`` without ``--no-plots``).
    joint_topic, odom_topic, pose_topic : str, optional
        Input topics, as ``--joint-topic``, ``--odom-topic`` and ``--pose-topic``.
    progress : TextIO, optional
        Stream of the evaluator's progress bar (display only; drawn only on a terminal).

    Returns
    -------
    EvalResult

    Raises
    ------
    BagEvalError
        For a bag or option the evaluator refuses.

    """
    return evaluate_bag(
        bag,
        params,
        out_dir,
        rate_hz=rate_hz,
        joint_topic=joint_topic,
        odom_topic=odom_topic,
        pose_topic=pose_topic,
        progress=progress,
        plots=plots,
    )


def _vehicle_digest(params: TerrainParams) -> str:
    """Return a short hash of the vehicle parameters, which alone shape a scenario's bag."""
    vehicle = {k: v for k, v in sorted(params.values.items()) if k.startswith('vehicle.')}
    text = json.dumps(vehicle, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:10]


def _number_tag(value: float | None) -> str:
    return 'full' if value is None else f'{value:g}'.replace('.', 'p')


def scenario_bag(
    name: str,
    params: TerrainParams,
    cache_dir: Path,
    *,
    duration_s: float | None = None,
    rate_hz: float = 50.0,
) -> Path:
    """
    Return the input bag of a demo scenario, writing it into a cache folder once.

    The bag is the one ``terrain_soil_demo_vehicle --write-bag`` writes (open loop,
    MCAP). Its folder name carries the scenario, duration, rate and a hash of the
    vehicle parameters; it is written under a temporary name and renamed when
    complete, so a folder of that name is always a whole bag and is reused.

    Parameters
    ----------
    name : str
        Scenario name (see :func:`terrain_soil.demo.scenarios.scenario_names`).
    params : TerrainParams
        Parameters whose vehicle drives the scenario.
    cache_dir : Path
        Folder of the cached bags (created).
    duration_s : float, optional
        Cut the scenario after this much simulated time [s].
    rate_hz : float, default 50.0
        Rate of the JointState and Odometry messages [Hz].

    Returns
    -------
    Path
        The bag folder.

    Raises
    ------
    ScenarioError
        For an unknown scenario or a rate that is not positive.

    """
    scenario = get_scenario(name)
    cache_dir = Path(cache_dir)
    tag = f'{name}_d{_number_tag(duration_s)}_r{_number_tag(rate_hz)}_{_vehicle_digest(params)}'
    path = cache_dir / tag
    if (path / 'metadata.yaml').is_file():
        return path
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = cache_dir / f'.{tag}.tmp-{os.getpid()}'
    if tmp.exists():
        shutil.rmtree(tmp)
    try:
        write_input_bag(
            tmp,
            run_scenario(scenario, params, rate_hz=rate_hz, duration_s=duration_s),
            params,
        )
        try:
            tmp.rename(path)
        except OSError:
            # Another process finished the same bag first: keep that one.
            if not (path / 'metadata.yaml').is_file():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return path


# Ray's head process asks the cloud metadata address (169.254.169.254) which cloud it is on,
# even with usage statistics off. The processes ray.init starts inherit this environment:
# an HTTP proxy on a closed loopback port for anything that is not loopback, so such a
# request fails at once on this machine instead of leaving it.
_DEAD_PROXY = f'http://{LOOPBACK}:9'
_NO_EGRESS_ENV = {
    'http_proxy': _DEAD_PROXY,
    'https_proxy': _DEAD_PROXY,
    'HTTP_PROXY': _DEAD_PROXY,
    'HTTPS_PROXY': _DEAD_PROXY,
    'no_proxy': f'{LOOPBACK},localhost,::1',
    'NO_PROXY': f'{LOOPBACK},localhost,::1',
}


@contextmanager
def _environ(changes: Mapping[str, str]) -> Iterator[None]:
    """Set environment variables for the duration of a block (child processes inherit them)."""
    saved = {k: os.environ.get(k) for k in changes}
    os.environ.update(changes)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def start_ray(address: str | None, workers: int | None) -> ModuleType:
    """
    Start a local Ray session, or join a cluster, and return the ``ray`` module.

    A running session of this process is reused. Ray's usage statistics are
    switched off before it is imported, and a local session (``address`` None)
    binds every server to 127.0.0.1, starts no dashboard, and its processes get an
    environment in which an HTTP request beyond loopback fails on the spot (Ray's
    head asks the cloud metadata service which cloud it runs on), so nothing leaves
    the machine.

    Parameters
    ----------
    address : str, optional
        Address of a running cluster (``ray start --head`` prints it, e.g.
        ``10.0.0.5:6379``, or ``auto``); a local session when None.
    workers : int, optional
        Number of CPUs (parallel cases) of a local session; all cores when None.
        Ignored with an address (the cluster has its own).

    Returns
    -------
    module
        The imported ``ray``.

    Raises
    ------
    SweepError
        When Ray is not installed, ``workers`` is not positive or Ray cannot start.

    """
    os.environ['RAY_USAGE_STATS_ENABLED'] = '0'
    if address is None:
        # Ray turns 127.0.0.1 into the machine's outward address unless it believes it runs
        # single-node (its switch for macOS and Windows, read when ray is imported); then
        # every gRPC server binds to 127.0.0.1 and all traffic stays on loopback.
        os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'
    try:
        import ray
    except ImportError as err:
        raise SweepError(
            f'Ray is not installed; install it with {INSTALL_HINT}, or run with --serial'
        ) from err
    if workers is not None and workers < 1:
        raise SweepError(f'--workers must be a positive integer, got {workers}')
    if ray.is_initialized():
        return ray
    if address is None:
        # When something imported ray before the switch was set, set Ray's copy of it.
        constants = getattr(getattr(ray, '_private', None), 'ray_constants', None)
        if getattr(constants, 'ENABLE_RAY_CLUSTER', False):
            constants.ENABLE_RAY_CLUSTER = False
    quiet: dict[str, Any] = {
        'log_to_driver': False,
        'logging_level': logging.WARNING,
        'configure_logging': True,
    }
    try:
        if address is None:
            with _environ(_NO_EGRESS_ENV):
                ray.init(
                    num_cpus=workers,
                    include_dashboard=False,
                    _node_ip_address=LOOPBACK,
                    **quiet,
                )
        else:
            ray.init(address=address, **quiet)
    except Exception as err:  # noqa: BLE001 - Ray raises many kinds; report one line
        where = 'a local Ray session' if address is None else f'Ray at {address}'
        reason = ' '.join(str(err).split()) or type(err).__name__
        raise SweepError(f'cannot start {where}: {reason}') from err
    node_ip = ray.util.get_node_ip_address()
    if address is None and node_ip != LOOPBACK:
        ray.shutdown()
        raise SweepError(
            f'the local Ray session took the address {node_ip}, not {LOOPBACK}; '
            'refusing to run beyond loopback'
        )
    return ray
