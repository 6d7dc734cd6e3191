"""Every benchmark module imports: a bench is not run by the tests, so a name it imports from
another module (or from the stack) that moved would otherwise go unnoticed until someone runs
it."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / 'bench'
MODULES = sorted(p.stem for p in BENCH.glob('*.py') if p.stem != '__init__')


@pytest.mark.parametrize('module', MODULES)
def test_the_benchmark_module_imports(module: str) -> None:
    importlib.import_module(f'bench.{module}')
