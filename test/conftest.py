"""
Shared test set-up: ROS 2 confined to loopback, in a domain of this test process.

The variables are set here, at import, because the RMW reads them when the
first rclpy context starts and conftest is imported before any test module.
Every process a test starts inherits them, so it talks to the test process
and to nothing else. Nothing here is autouse and nothing imports rclpy at
module level, so tests that do not use ROS pay nothing.
"""

from __future__ import annotations

from collections.abc import Iterator
import os
from pathlib import Path
from typing import Any

import pytest
from terrain_soil.core.params import default_values, params_yaml, TerrainParams
from terrain_soil.ros.env import reserve_domain_id, set_loopback_env

#: ROS domain of this test process (distinct per process, see ros_env.reserve_domain_id).
ROS_DOMAIN_ID = reserve_domain_id()
set_loopback_env(ROS_DOMAIN_ID)


def pytest_configure(config: pytest.Config) -> None:
    """Register the markers of the ROS tests."""
    config.addinivalue_line(
        'markers',
        'colcon: builds the package with colcon and runs the installed node '
        "(deselect with -m 'not colcon')",
    )


@pytest.fixture(scope='session')
def ros_domain_id() -> int:
    """Return the ROS domain id of this test process [-]."""
    return ROS_DOMAIN_ID


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Return the environment for a ROS subprocess of a test: loopback, this process's domain."""
    return dict(os.environ)


@pytest.fixture
def ros_context() -> Iterator[Any]:
    """
    Yield a fresh rclpy context for one test, shut down afterwards.

    Tests that need command-line ROS arguments create their own context instead.
    """
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def coarse_params_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Write a parameters file of the Stryker on a 0.1 m grid (coarse, for fast tool tests)."""
    values = default_values()
    values['grid.resolution_m'] = 0.1
    path = tmp_path_factory.mktemp('params') / 'coarse.yaml'
    path.write_text(params_yaml(values))
    return path


@pytest.fixture(scope='module')
def coarse_params(coarse_params_file: Path) -> TerrainParams:
    """Load the parameters of :func:`coarse_params_file`."""
    return TerrainParams.from_yaml(coarse_params_file)


@pytest.fixture(scope='module')
def params_file(coarse_params_file: Path) -> Path:
    """Return the parameters file of the tool tests (the coarse grid)."""
    return coarse_params_file


@pytest.fixture(scope='module')
def params(coarse_params: TerrainParams) -> TerrainParams:
    """Return the parameters of the tool tests (the coarse grid)."""
    return coarse_params
