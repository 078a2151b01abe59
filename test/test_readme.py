"""The README's generated tables are current, and CI runs the README's test command."""

from __future__ import annotations

import importlib.machinery
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _sync_docs():
    loader = importlib.machinery.SourceFileLoader("sync_docs", str(ROOT / "scripts" / "sync-docs"))
    spec = importlib.util.spec_from_loader("sync_docs", loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def test_readme_tables_are_generated_from_the_code():
    sync = _sync_docs()
    readme = (ROOT / "README.md").read_text()
    assert sync.fill(readme, sync.generated_sections()) == readme, (
        "README.md is out of date: run scripts/sync-docs")


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert "./scripts/test" in readme
    assert "bash scripts/test" in ci
    assert "exit 1" in (ROOT / "scripts" / "test").read_text()  # pytest's 5 is a failure
