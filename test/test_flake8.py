"""ament_flake8, ROS's flake8 with its default configuration, finds nothing in the package."""

import os
from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The package's Python: what ament_flake8 checks by default in a clean checkout, named
#: so that .venv, build/, install/ and log/ (colcon in the source tree) are not linted.
LINTED = ['terrain_soil', 'test', 'launch', 'benchmarks', 'setup.py']


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)  # ament_flake8 walks the working directory for AMENT_IGNORE
    assert all(os.path.exists(path) for path in LINTED), LINTED
    rc, errors = main_with_errors(argv=LINTED)
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
