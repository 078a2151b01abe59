"""
Environment that keeps terrain_soil's DDS traffic on this machine.

Every test, benchmark and demo process of terrain_soil uses Fast DDS with the
loopback profile ``msg_config/fastdds_loopback.xml`` (UDPv4 on 127.0.0.1 plus
shared memory, discovery peer 127.0.0.1) and a ROS domain of its own, so that
concurrent runs neither leave the host nor see each other. The variables must
be set before anything loads ``rclpy`` (the RMW reads them when a context
starts); this module therefore does not import ``rclpy``.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
import fcntl
import os
import tempfile

from terrain_soil.bridge.topics import msg_config_dir

__all__ = [
    'DOMAIN_ID_MAX',
    'domain_id_for',
    'loopback_env',
    'loopback_env_missing',
    'reserve_domain_id',
    'set_loopback_env',
]

#: Largest ROS domain id that maps to valid UDP ports with the default port base.
DOMAIN_ID_MAX = 101
# Domains 0 (everyone's default) and 1..9 (commonly used by hand) are left alone.
_FIRST_FREE_DOMAIN = 10
# Lock files of the domains this process reserved; held open for the life of the process.
_RESERVED: dict[int, int] = {}


def domain_id_for(key: int) -> int:
    """
    Derive a ROS domain id in [10, 101] from an integer, e.g. a process id.

    Parameters
    ----------
    key : int
        Any integer; different keys modulo 92 give different domains.

    Returns
    -------
    int
        Domain id [-].

    """
    return _FIRST_FREE_DOMAIN + key % (DOMAIN_ID_MAX - _FIRST_FREE_DOMAIN + 1)


def reserve_domain_id(key: int | None = None) -> int:
    """
    Reserve a domain id that no other caller of this function holds, until this process exits.

    Starts at :func:`domain_id_for` of ``key`` (default: the process id) and takes
    the first domain whose lock file (``terrain_soil_ros_domain_<id>.lock`` in the
    temporary directory) it can lock, so that concurrent test, benchmark and demo
    runs never share a domain. The lock goes with the process; child processes
    use the parent's domain through the environment.

    Returns
    -------
    int
        Domain id [-].

    Raises
    ------
    RuntimeError
        When every domain in [10, 101] is held.

    """
    start = domain_id_for(os.getpid() if key is None else key)
    span = DOMAIN_ID_MAX - _FIRST_FREE_DOMAIN + 1
    for k in range(span):
        domain_id = _FIRST_FREE_DOMAIN + (start - _FIRST_FREE_DOMAIN + k) % span
        if domain_id in _RESERVED:
            return domain_id
        path = os.path.join(tempfile.gettempdir(), f'terrain_soil_ros_domain_{domain_id}.lock')
        fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _RESERVED[domain_id] = fd
        return domain_id
    raise RuntimeError(f'every ROS domain in [{_FIRST_FREE_DOMAIN}, {DOMAIN_ID_MAX}] is in use')


def loopback_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """
    Build a process environment that confines ROS 2 to loopback in one domain.

    Parameters
    ----------
    domain_id : int
        ROS domain id, 0 to 101 [-].
    base : Mapping, optional
        Environment to start from; ``os.environ`` when omitted.

    Returns
    -------
    dict
        ``base`` plus ``FASTRTPS_DEFAULT_PROFILES_FILE`` (absolute path of the
        loopback profile), ``ROS_DOMAIN_ID``, ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``
        and ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.

    Raises
    ------
    ValueError
        For a domain id outside 0 to 101.

    """
    if not 0 <= domain_id <= DOMAIN_ID_MAX:
        raise ValueError(f'ROS domain id must be in [0, {DOMAIN_ID_MAX}], got {domain_id}')
    env = dict(os.environ if base is None else base)
    env.update(
        FASTRTPS_DEFAULT_PROFILES_FILE=str((msg_config_dir() / 'fastdds_loopback.xml').resolve()),
        ROS_DOMAIN_ID=str(domain_id),
        RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
    )
    # A static-peers list from the caller's shell would re-open discovery beyond loopback.
    env.pop('ROS_STATIC_PEERS', None)
    # ROS_LOCALHOST_ONLY is deprecated in Jazzy and conflicts with the discovery range.
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def set_loopback_env(
    domain_id: int, environ: MutableMapping[str, str] | None = None
) -> dict[str, str]:
    """
    Put the loopback variables of :func:`loopback_env` into ``environ`` (default ``os.environ``).

    Call it before ``rclpy`` is imported. Returns the four loopback variables.
    """
    target = os.environ if environ is None else environ
    env = loopback_env(domain_id, base={})
    for name in ('ROS_STATIC_PEERS', 'ROS_LOCALHOST_ONLY'):
        target.pop(name, None)
    target.update(env)
    return env


def loopback_env_missing(environ: Mapping[str, str] | None = None) -> str:
    """
    List the loopback variables missing from ``environ`` (default ``os.environ``), '' if none.

    A process that starts rclpy checks this first: without the loopback profile
    Fast DDS discovery goes out of every interface.
    """
    environ = os.environ if environ is None else environ
    return ', '.join(
        k for k in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_DOMAIN_ID') if k not in environ
    )
