"""ament_pep257, ROS's docstring check with its default convention, finds nothing."""

import os

from ament_pep257.main import main
import pytest
from test_flake8 import LINTED, ROOT


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    assert all(os.path.exists(path) for path in LINTED), LINTED
    rc = main(argv=LINTED)
    assert rc == 0, 'Found code style errors / warnings'
