"""Errors of the bag tools: every one derives from BagError and names the file concerned."""

from __future__ import annotations

from pathlib import Path

import pytest

from positioner_bag import BagNotFoundError, open_bag


def test_a_missing_bag_names_the_path_in_one_line(tmp_path: Path) -> None:
    path = tmp_path / 'absent'
    with pytest.raises(BagNotFoundError) as caught:
        open_bag(path)
    assert str(path) in str(caught.value)
    assert '\n' not in str(caught.value)
