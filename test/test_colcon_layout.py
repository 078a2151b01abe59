"""
The colcon install of terrain_soil: its layout, and the installed node runs and publishes.

``colcon build`` (from the venv) builds the source tree into a temporary
build/install base; the installed executable is then started as ``ros2 run``
would start it, after sourcing ``install/setup.bash``. Deselect with
``-m "not colcon"``. The launch file is checked as Python only: launch_ros is
not installable here.
"""

from __future__ import annotations

import ast
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from ros_test_utils import REPO, OutputCollector, fresh_context, spin_until, start_process
from terrain_soil.core.params import TerrainParams

COLCON = Path(sys.executable).parent / "colcon"
LAUNCH_FILE = REPO / "launch" / "terrain_soil.launch.py"


@pytest.fixture(scope="module")
def install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``colcon build`` of the repository into a temporary install base."""
    base = tmp_path_factory.mktemp("colcon")
    env = dict(os.environ, PATH=f"{COLCON.parent}{os.pathsep}{os.environ.get('PATH', '')}")
    run = subprocess.run(
        [str(COLCON), "--log-base", str(base / "log"), "build", "--base-paths", str(REPO),
         "--build-base", str(base / "build"), "--install-base", str(base / "install")],
        cwd=base, env=env, capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    return base / "install"


@pytest.mark.colcon
def test_install_layout(install: Path) -> None:
    prefix = install / "terrain_soil"
    share = prefix / "share" / "terrain_soil"
    executable = prefix / "lib" / "terrain_soil" / "terrain_soil_node"
    assert executable.is_file() and os.access(executable, os.X_OK)
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "terrain_soil").is_file()
    assert (share / "package.xml").is_file()
    assert (share / "config" / "stryker_cl.yaml").is_file()
    assert {p.name for p in (share / "msg_config").iterdir()} >= {"topics.yaml", "fastdds_loopback.xml"}
    assert (share / "launch" / LAUNCH_FILE.name).is_file()
    assert (install / "setup.bash").is_file()


@pytest.mark.colcon
def test_installed_node_starts_and_publishes(install: Path) -> None:
    prefix = install / "terrain_soil"
    share = prefix / "share" / "terrain_soil"
    executable = prefix / "lib" / "terrain_soil" / "terrain_soil_node"
    # What `ros2 run terrain_soil terrain_soil_node` does after sourcing the install.
    command = (f"source {shlex.quote(str(install / 'setup.bash'))} && exec "
               f"{shlex.quote(str(executable))} --ros-args --params-file "
               f"{shlex.quote(str(share / 'config' / 'stryker_cl.yaml'))}")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    process = start_process(["bash", "-c", command], env)
    context = fresh_context()
    tester = rclpy.create_node("colcon_tester", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(tester)
    collector = OutputCollector(tester, TerrainParams.from_mapping().wheel_names)
    try:
        spin_until(executor, lambda: len(collector.out.snapshots) >= 3 or not process.alive, 30.0,
                   "snapshots of the installed node on /terrain_soil/wheels/snapshot")
        assert process.alive, process.output()
        assert len(collector.out.snapshots) >= 3
    finally:
        executor.shutdown()
        tester.destroy_node()
        rclpy.try_shutdown(context=context)
        _, stderr = process.stop()
    # The installed package, not the source tree, served the node.
    assert f"topics from {share / 'msg_config'}" in stderr, stderr
    assert "Traceback" not in stderr


def test_launch_file_is_valid_and_starts_the_node_with_the_stryker_params() -> None:
    source = LAUNCH_FILE.read_text()
    tree = ast.parse(source, filename=str(LAUNCH_FILE))
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in functions
    keywords = {kw.arg: kw.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                and getattr(node.func, "id", "") == "Node" for kw in node.keywords}
    assert ast.literal_eval(keywords["package"]) == "terrain_soil"
    assert ast.literal_eval(keywords["executable"]) == "terrain_soil_node"
    assert ast.literal_eval(keywords["name"]) == "terrain_soil"
    strings = {n.value for n in ast.walk(tree)
               if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert {"config", "stryker_cl.yaml", "params_file", "use_sim_time"} <= strings
    imports = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert {"launch", "launch_ros.actions"} <= imports
