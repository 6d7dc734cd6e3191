"""Every package has one base error; every error it defines derives from it.

Errors raised for bad configuration or input are ValueErrors too, so a caller that knows only
the standard library still catches them. One table, every package under src/ (but the
interfaces): a new package without an errors.py, or an error class outside its base, fails.
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

BASES = {
    'positioner_description': 'DescriptionError',
    'positioner_runtime': 'PositionerRuntimeError',
    'positioner_sim': 'SimError',
    'positioner_control': 'ControlError',
    'positioner_driver': 'DriverError',
    'positioner_bag': 'BagError',
    'positioner_analysis': 'AnalysisError',
    'positioner_bringup': 'BringupError',
    'positioner_campaign': 'CampaignError',
}
"""The base error of each package."""

VALUE_ERRORS = {
    'positioner_description': ('ConfigError',),
    'positioner_runtime': ('ConfigError',),
    'positioner_sim': ('ConfigError',),
    'positioner_control': ('ConfigError', 'EstimationError', 'TrajectoryError'),
    'positioner_driver': ('ConfigError', 'CalibrationError'),
    'positioner_bringup': ('ConfigError',),
    'positioner_campaign': ('SpecError',),
}
"""The errors of bad configuration or input, which are ValueErrors as well."""


def error_classes(package: str) -> list[type[BaseException]]:
    module = importlib.import_module(f'{package}.errors')
    return [
        cls
        for _, cls in inspect.getmembers(module, inspect.isclass)
        if issubclass(cls, BaseException) and cls.__module__ == module.__name__
    ]


def error_class(package: str, name: str) -> type[BaseException]:
    cls: type[BaseException] = getattr(importlib.import_module(f'{package}.errors'), name)
    return cls


def test_every_python_package_has_its_base_error() -> None:
    packages = {
        xml.parent.name
        for xml in (ROOT / 'src').glob('*/package.xml')
        if (xml.parent / 'setup.py').exists()
    }
    assert packages == set(BASES)


@pytest.mark.parametrize(
    ('package', 'cls'),
    [(package, cls) for package in BASES for cls in error_classes(package)],
    ids=lambda value: value if isinstance(value, str) else value.__name__,
)
def test_every_error_of_a_package_derives_from_its_base(package: str, cls: type) -> None:
    assert issubclass(cls, error_class(package, BASES[package]))


@pytest.mark.parametrize(
    ('package', 'name'),
    [(package, name) for package, names in VALUE_ERRORS.items() for name in names],
)
def test_a_configuration_or_input_error_is_a_value_error_under_the_base(
    package: str, name: str
) -> None:
    cls = error_class(package, name)
    assert issubclass(cls, ValueError)
    assert issubclass(cls, error_class(package, BASES[package]))
