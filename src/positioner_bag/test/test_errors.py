"""Errors of the bag tools: every one derives from BagError and names the file concerned."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

import positioner_bag.errors as errors
from positioner_bag import BagError, BagNotFoundError, open_bag

ERROR_CLASSES = [
    cls
    for _, cls in inspect.getmembers(errors, inspect.isclass)
    if issubclass(cls, BaseException) and cls.__module__ == errors.__name__
]


@pytest.mark.parametrize('cls', ERROR_CLASSES, ids=lambda cls: cls.__name__)
def test_every_bag_error_derives_from_bag_error(cls: type) -> None:
    assert issubclass(cls, BagError)


def test_a_missing_bag_names_the_path_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / 'absent'
    with pytest.raises(BagNotFoundError) as caught:
        open_bag(path)
    assert str(path) in str(caught.value)
    assert '\n' not in str(caught.value)
