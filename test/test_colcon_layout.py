"""
The colcon install of terrain_soil: its layout, and the installed node runs and publishes.

``colcon build`` (from the venv) builds the source tree into a temporary
build/install base; the installed executable is then started as ``ros2 run``
would start it, after sourcing ``install/setup.bash``. Deselect with
``-m "not colcon"``. launch and launch_ros are not installable from PyPI: the
launch file runs against stand-ins of them, and its node, executable and default
parameters file are checked against the install.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
import shlex
import subprocess
import sys
import types

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from ros_test_utils import fresh_context, OutputCollector, REPO, spin_until, start_process
from terrain_soil.core.params import TerrainParams
import yaml

COLCON = Path(sys.executable).parent / 'colcon'
LAUNCH_FILE = REPO / 'launch' / 'terrain_soil.launch.py'


@pytest.fixture(scope='module')
def install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``colcon build`` of the repository into a temporary install base."""
    base = tmp_path_factory.mktemp('colcon')
    env = dict(os.environ, PATH=f'{COLCON.parent}{os.pathsep}{os.environ.get("PATH", "")}')
    run = subprocess.run(
        [
            str(COLCON),
            '--log-base',
            str(base / 'log'),
            'build',
            '--base-paths',
            str(REPO),
            '--build-base',
            str(base / 'build'),
            '--install-base',
            str(base / 'install'),
        ],
        cwd=base,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    return base / 'install'


@pytest.mark.colcon
def test_install_layout(install: Path) -> None:
    prefix = install / 'terrain_soil'
    share = prefix / 'share' / 'terrain_soil'
    executable = prefix / 'lib' / 'terrain_soil' / 'terrain_soil_node'
    assert executable.is_file() and os.access(executable, os.X_OK)
    assert (
        prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'terrain_soil'
    ).is_file()
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'stryker_cl.yaml').is_file()
    assert {p.name for p in (share / 'msg_config').iterdir()} >= {
        'topics.yaml',
        'fastdds_loopback.xml',
    }
    assert (share / 'launch' / LAUNCH_FILE.name).is_file()
    assert (install / 'setup.bash').is_file()


@pytest.mark.colcon
def test_installed_node_starts_and_publishes(install: Path) -> None:
    prefix = install / 'terrain_soil'
    share = prefix / 'share' / 'terrain_soil'
    executable = prefix / 'lib' / 'terrain_soil' / 'terrain_soil_node'
    # What `ros2 run terrain_soil terrain_soil_node` does after sourcing the install.
    command = (
        f'source {shlex.quote(str(install / "setup.bash"))} && exec '
        f'{shlex.quote(str(executable))} --ros-args --params-file '
        f'{shlex.quote(str(share / "config" / "stryker_cl.yaml"))}'
    )
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH')}
    process = start_process(['bash', '-c', command], env)
    context = fresh_context()
    tester = rclpy.create_node('colcon_tester', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(tester)
    collector = OutputCollector(tester, TerrainParams.from_mapping().wheel_names)
    try:
        spin_until(
            executor,
            lambda: len(collector.out.snapshots) >= 3 or not process.alive,
            30.0,
            'snapshots of the installed node on /terrain_soil/wheels/snapshot',
        )
        assert process.alive, process.output()
        assert len(collector.out.snapshots) >= 3
    finally:
        executor.shutdown()
        tester.destroy_node()
        rclpy.try_shutdown(context=context)
        _, stderr = process.stop()
    # The installed package, not the source tree, served the node.
    assert f'topics from {share / "msg_config"}' in stderr, stderr
    assert 'Traceback' not in stderr


# --- the launch file, run against stand-ins of launch and launch_ros ------------------------


class _LaunchDescription:
    """Stand-in of launch.LaunchDescription."""

    def __init__(self, initial_entities=None, *, deprecated_reason=None):
        self.entities = list(initial_entities or [])


class _DeclareLaunchArgument:
    """Stand-in of launch.actions.DeclareLaunchArgument."""

    def __init__(
        self, name, *, default_value=None, description=None, choices=None, condition=None
    ):
        self.name, self.default_value, self.description = name, default_value, description


class _LaunchConfiguration:
    """Stand-in of launch.substitutions.LaunchConfiguration."""

    def __init__(self, variable_name, *, default=None):
        self.variable_name, self.default = variable_name, default


class _PathJoinSubstitution:
    """Stand-in of launch.substitutions.PathJoinSubstitution."""

    def __init__(self, substitutions):
        self.substitutions = list(substitutions)


class _FindPackageShare:
    """Stand-in of launch_ros.substitutions.FindPackageShare."""

    def __init__(self, package):
        self.package = package


class _ParameterValue:
    """Stand-in of launch_ros.parameter_descriptions.ParameterValue."""

    def __init__(self, value, *, value_type=None):
        self.value, self.value_type = value, value_type


#: The keyword arguments launch_ros's Node takes, its own and those it passes to ExecuteProcess.
_NODE_KWARGS = {
    'executable',
    'package',
    'name',
    'namespace',
    'exec_name',
    'parameters',
    'remappings',
    'ros_arguments',
    'arguments',
    'output',
    'emulate_tty',
    'respawn',
    'respawn_delay',
    'env',
    'additional_env',
    'cwd',
    'prefix',
    'shell',
    'sigterm_timeout',
    'sigkill_timeout',
    'on_exit',
    'log_cmd',
    'cached_output',
    'condition',
}


class _Node:
    """Stand-in of launch_ros.actions.Node."""

    def __init__(self, **kwargs):
        unknown = set(kwargs) - _NODE_KWARGS
        assert not unknown, f'launch_ros.actions.Node takes no {sorted(unknown)}'
        assert 'executable' in kwargs, 'launch_ros.actions.Node needs executable='
        self.kwargs = kwargs


def _stand_in_launch(monkeypatch: pytest.MonkeyPatch) -> None:
    """
    Put recording stand-ins of launch and launch_ros in ``sys.modules`` for one test.

    They take the arguments of the real classes (same names, same keyword-only ones), so a
    misspelt keyword fails here as it would under ``ros2 launch``. launch is not on PyPI;
    the stand-ins replace it even where it is installed, so every machine checks the same.
    """
    modules = {
        'launch': {'LaunchDescription': _LaunchDescription},
        'launch.actions': {'DeclareLaunchArgument': _DeclareLaunchArgument},
        'launch.substitutions': {
            'LaunchConfiguration': _LaunchConfiguration,
            'PathJoinSubstitution': _PathJoinSubstitution,
        },
        'launch_ros': {},
        'launch_ros.actions': {'Node': _Node},
        'launch_ros.parameter_descriptions': {'ParameterValue': _ParameterValue},
        'launch_ros.substitutions': {'FindPackageShare': _FindPackageShare},
    }
    for name, attributes in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        module.__path__ = []  # a package, so that its submodules import
        monkeypatch.setitem(sys.modules, name, module)


def _perform(value, arguments: dict[str, str], shares: dict[str, Path]):
    """Resolve a launch argument value or a node parameter as ``ros2 launch`` does."""
    if value is None or isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, (list, tuple)):
        return ''.join(str(_perform(v, arguments, shares)) for v in value)
    if isinstance(value, dict):
        return {k: _perform(v, arguments, shares) for k, v in value.items()}
    if isinstance(value, str):
        return value
    if isinstance(value, _LaunchConfiguration):
        return arguments[value.variable_name]
    if isinstance(value, _FindPackageShare):
        return str(shares[value.package])
    if isinstance(value, _PathJoinSubstitution):
        return os.path.join(*(str(_perform(v, arguments, shares)) for v in value.substitutions))
    if isinstance(value, _ParameterValue):
        text = _perform(value.value, arguments, shares)
        if value.value_type is str:
            return text
        typed = yaml.safe_load(text)  # as launch_ros reads a value of another or no type
        if value.value_type is None:
            return typed
        assert type(typed) is value.value_type, (text, value.value_type)
        return typed
    raise AssertionError(f'unexpected launch value {value!r}')


def _launched_node(install: Path, monkeypatch: pytest.MonkeyPatch, **overrides: str):
    """Run the launch file: its Node action, and the node's parameters resolved."""
    _stand_in_launch(monkeypatch)
    spec = importlib.util.spec_from_file_location('terrain_soil_launch_file', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    assert isinstance(description, _LaunchDescription)
    declared = [e for e in description.entities if isinstance(e, _DeclareLaunchArgument)]
    nodes = [e for e in description.entities if isinstance(e, _Node)]
    assert len(nodes) == 1 and len(declared) + 1 == len(description.entities)
    assert [a.name for a in declared] == ['params_file', 'use_sim_time']
    assert all(a.description for a in declared)
    shares = {'terrain_soil': install / 'terrain_soil' / 'share' / 'terrain_soil'}
    arguments = {a.name: _perform(a.default_value, {}, shares) for a in declared}
    assert set(overrides) <= set(arguments), overrides
    arguments.update(overrides)
    node = nodes[0].kwargs
    return node, [_perform(p, arguments, shares) for p in node['parameters']]


@pytest.mark.colcon
def test_launch_file_is_valid_and_starts_the_node_with_the_stryker_params(
    install: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    prefix = install / 'terrain_soil'
    node, parameters = _launched_node(install, monkeypatch)
    assert (node['package'], node['executable'], node['name']) == (
        'terrain_soil',
        'terrain_soil_node',
        'terrain_soil',
    )
    # ros2 launch runs <prefix>/lib/<package>/<executable>.
    assert (prefix / 'lib' / node['package'] / node['executable']).is_file()
    # Defaults: the installed Stryker-on-CL parameters, the system clock.
    installed = prefix / 'share' / 'terrain_soil' / 'config' / 'stryker_cl.yaml'
    assert parameters == [str(installed), {'use_sim_time': False}]
    assert installed.read_text() == (REPO / 'config' / 'stryker_cl.yaml').read_text()
    # The parameters file is for a node of the name the launch file gives it.
    assert list(yaml.safe_load(installed.read_text())) == [node['name']]
    TerrainParams.from_yaml(installed)

    _, parameters = _launched_node(
        install, monkeypatch, params_file='/tmp/mine.yaml', use_sim_time='true'
    )
    assert parameters == ['/tmp/mine.yaml', {'use_sim_time': True}]
