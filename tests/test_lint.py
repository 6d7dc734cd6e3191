"""Lint gate: ruff (check + format) on src/ tests/ bench/, mypy --strict on the configured core.

The mypy file list is ``[tool.mypy] files`` in pyproject.toml: add your core modules there.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_DIRS = [d for d in ('src', 'tests', 'bench', 'conftest.py') if (ROOT / d).exists()]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, '-m', *args], cwd=ROOT, capture_output=True, text=True, check=False
    )


@pytest.mark.parametrize(
    'command',
    [('ruff', 'check', '--no-cache'), ('ruff', 'format', '--check', '--no-cache')],
    ids=['ruff-check', 'ruff-format'],
)
def test_ruff_finds_nothing_to_complain_about(command: tuple[str, ...]) -> None:
    result = _run(*command, *LINT_DIRS)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_strict_passes_on_the_core_modules() -> None:
    result = _run('mypy', '--no-incremental', '--config-file', 'pyproject.toml')
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_rejects_a_violation(tmp_path: Path) -> None:
    bad = tmp_path / 'bad.py'
    bad.write_text('import os\nx = "double quotes"\n')
    result = _run(
        'ruff', 'check', '--no-cache', '--config', str(ROOT / 'pyproject.toml'), str(bad)
    )
    assert result.returncode != 0
    assert 'F401' in result.stdout and 'Q000' in result.stdout
