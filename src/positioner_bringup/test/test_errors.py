"""Errors of the bringup: one base class; the CLI prints every package's error as one line."""

from __future__ import annotations

import argparse
import inspect

import pytest

import positioner_bringup.errors as errors
from positioner_analysis.errors import AnalysisError
from positioner_bag.errors import BagError
from positioner_bringup import cli
from positioner_bringup.errors import BringupError
from positioner_bringup.experiment import ExperimentError
from positioner_bringup.graph import GraphError
from positioner_bringup.processes import ProcessError
from positioner_control.errors import ControlError
from positioner_description.errors import DescriptionError
from positioner_runtime.errors import PositionerRuntimeError

ERROR_CLASSES = [
    cls
    for _, cls in inspect.getmembers(errors, inspect.isclass)
    if issubclass(cls, BaseException) and cls.__module__ == errors.__name__
] + [ExperimentError, GraphError, ProcessError]


@pytest.mark.parametrize(
    'base',
    [
        BringupError,
        AnalysisError,
        BagError,
        DescriptionError,
        ControlError,
        PositionerRuntimeError,
    ],
    ids=lambda cls: cls.__name__,
)
def test_the_cli_prints_a_package_error_as_one_line_and_exits_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], base: type[Exception]
) -> None:
    def fail(_: argparse.Namespace) -> int:
        raise base('stage.yaml: platen.mass_kg:\n  expected a number')

    monkeypatch.setitem(cli.COMMANDS, 'fail', ('always fails', lambda _: None, fail))
    assert cli.main(['fail']) == 2
    err = capsys.readouterr().err
    assert err == 'positioner fail: error: stage.yaml: platen.mass_kg: expected a number\n'
