"""
The package's layering, checked on its source: subpackages as floors, imports pointing down.

physics (1) -> core (2) -> bridge (3) -> report (4) -> bag, ros (5) -> demo, paper,
sweep (6). A module imports only from its own floor or lower; only ros/ and the demo
vehicle import rclpy and ROS messages, only bag/ imports rosbags, only report/ imports
matplotlib, only sweep/ imports Ray, pyarrow and SciPy, and physics/ imports NumPy and
nothing else of the package.
"""

from __future__ import annotations

import ast
from pathlib import Path
import subprocess
import sys

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'terrain_soil'
FLOORS = {
    'physics': 1,
    'core': 2,
    'bridge': 3,
    'report': 4,
    'bag': 5,
    'ros': 5,
    'demo': 6,
    'paper': 6,
    'sweep': 6,
}
# The sweep extra (Ray, Parquet, SciPy): imported by sweep/ only, so nothing else needs it.
SWEEP_MODULES = ('ray', 'pyarrow', 'scipy')
ROS_MODULES = (
    'rclpy',
    'builtin_interfaces',
    'rcl_interfaces',
    'rosgraph_msgs',
    'std_srvs',
    'ament_index_python',
    'launch',
    'launch_ros',
)
MAX_LINES = 700


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob('*.py'))


def _imports(path: Path) -> list[str]:
    """Every module ``path`` imports, at module level or inside functions."""
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == 'terrain_soil':
                names += [f'terrain_soil.{alias.name}' for alias in node.names]
            else:
                names.append(node.module)
    return names


def _subpackage(path: Path) -> str:
    return path.relative_to(PACKAGE).parts[0]


def _is_ros(module: str) -> bool:
    top = module.split('.')[0]
    return top in ROS_MODULES or top.endswith('_msgs')


def test_the_package_holds_subpackages_only() -> None:
    loose = sorted(
        p.name
        for p in PACKAGE.iterdir()
        if p.is_file() and p.name not in ('__init__.py', 'py.typed')
    )
    assert loose == []
    assert sorted(
        p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != '__pycache__'
    ) == sorted(FLOORS)


@pytest.mark.parametrize('path', _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_only(path: Path) -> None:
    if path.parent == PACKAGE:
        return
    own = _subpackage(path)
    for module in _imports(path):
        parts = module.split('.')
        if parts[0] != 'terrain_soil':
            continue
        assert len(parts) > 1 and parts[1] in FLOORS, f'{module}: import a subpackage module'
        assert FLOORS[parts[1]] <= FLOORS[own], f'{own}/{path.name} imports upward: {module}'
        if own == 'physics':
            assert parts[1] == 'physics', f'physics/{path.name} imports {module}'


@pytest.mark.parametrize('path', _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_heavy_and_ros_imports_stay_in_their_layer(path: Path) -> None:
    own = _subpackage(path) if path.parent != PACKAGE else ''
    rel = str(path.relative_to(PACKAGE))
    for module in _imports(path):
        top = module.split('.')[0]
        if _is_ros(module):
            assert own == 'ros' or rel == 'demo/vehicle.py', f'{rel} imports {module}'
        if top == 'rosbags':
            assert own == 'bag', f'{rel} imports {module}'
        if top == 'matplotlib':
            assert own == 'report', f'{rel} imports {module}'
        if top in SWEEP_MODULES:
            assert own == 'sweep', f'{rel} imports {module}'
        if own == 'physics':
            assert (
                top in ('numpy', 'terrain_soil', '__future__') or top in sys.stdlib_module_names
            ), f'{rel} imports {module}'


@pytest.mark.parametrize('path', _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_is_over_700_lines(path: Path) -> None:
    assert len(path.read_text().splitlines()) <= MAX_LINES


def test_the_loopback_env_helper_imports_neither_the_model_nor_numba() -> None:
    code = (
        'import sys, terrain_soil.ros.env; '
        'print(",".join(m for m in sys.modules if m == "numba" or m.startswith('
        '("terrain_soil.core", "terrain_soil.bridge.loop", "rclpy"))))'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ''
