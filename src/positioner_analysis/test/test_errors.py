"""Errors of the run analysis: every one derives from AnalysisError."""

from __future__ import annotations

import inspect

import pytest

import positioner_analysis.errors as errors
from positioner_analysis import AnalysisError

ERROR_CLASSES = [
    cls
    for _, cls in inspect.getmembers(errors, inspect.isclass)
    if issubclass(cls, BaseException) and cls.__module__ == errors.__name__
]


@pytest.mark.parametrize('cls', ERROR_CLASSES, ids=lambda cls: cls.__name__)
def test_every_analysis_error_derives_from_analysis_error(cls: type) -> None:
    assert issubclass(cls, AnalysisError)
