"""``positioner bag info`` / ``positioner bag reindex`` through the main CLI."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from positioner_bringup.cli import main


def test_bag_info_prints_topics_and_counts(
    capsys: pytest.CaptureFixture[str], rosbag2_made: Path
) -> None:
    assert main(['bag', 'info', str(rosbag2_made / 'talker')]) == 0
    out = capsys.readouterr().out
    assert '/topic' in out and 'std_msgs/msg/String' in out and 'Messages:     20' in out


def test_bag_info_on_a_missing_path_fails_with_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(['bag', 'info', str(tmp_path / 'nope')]) == 1
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'does not exist' in err


def test_bag_reindex_writes_metadata_for_a_bag_without_it(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, rosbag2_made: Path
) -> None:
    copy = tmp_path / 'mf'
    shutil.copytree(rosbag2_made / 'multiple_files', copy)
    for path in [copy, *copy.iterdir()]:
        path.chmod(0o755)
    assert main(['bag', 'reindex', str(copy)]) == 0
    assert (copy / 'metadata.yaml').is_file()
    assert '3177 messages' in capsys.readouterr().out
