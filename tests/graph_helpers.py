"""Helpers of the whole-graph tests: run the ``positioner`` CLI, read a run's metrics."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
ARTIFACTS = REPO / 'test-artifacts'


def artifact_dir(name: str) -> Path:
    """``test-artifacts/<name>/`` (git-ignored; CI uploads it), fresh for this run."""
    path = ARTIFACTS / name / time.strftime('%Y%m%dT%H%M%S')
    path.mkdir(parents=True, exist_ok=True)
    return path


def positioner(*args: str, timeout_s: float = 240.0) -> subprocess.CompletedProcess[str]:
    """Run the installed ``positioner`` CLI (inherits this run's ROS_DOMAIN_ID)."""
    return subprocess.run(
        ['positioner', *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=REPO,
        env=dict(os.environ),
    )


def run_folder(result: subprocess.CompletedProcess[str]) -> Path:
    """The run folder: the last line of stdout."""
    lines = result.stdout.strip().splitlines()
    assert result.returncode == 0, f'exit {result.returncode}\n{result.stdout}\n{result.stderr}'
    assert lines, result.stderr
    folder = Path(lines[-1])
    assert folder.is_dir(), f'last line is not a folder: {lines[-1]!r}'
    return folder


def metric(folder: Path, name: str, source: str = 'estimate') -> float:
    data: dict[str, Any] = json.loads((folder / 'metrics.json').read_text('utf8'))
    for item in data['metrics']:
        if item['name'] == name and item['source'] == source:
            return float(item['value'])
    raise AssertionError(
        f'{name} ({source}) not in {folder}/metrics.json: {data.get("not_computed")}'
    )


def bag_completeness(folder: Path) -> dict[str, dict[str, int]]:
    """``metrics.json``'s ``bag_completeness`` by topic: messages, gaps, head, tail, missing."""
    data: dict[str, Any] = json.loads((folder / 'metrics.json').read_text('utf8'))
    assert 'bag_completeness' in data, f'no bag_completeness in {folder}/metrics.json'
    return {row['topic']: row for row in data['bag_completeness']}


def assert_bag_holds_every_sample(folder: Path, *, lockstep: bool = True) -> None:
    """Lockstep: 0 missing sample_index on every recorded loop topic. Real time: 0 lost in
    recording (``lost``: a sample a downstream topic answered that the bag lacks); the loop
    skipping to the newest sample leaves gaps, and it starts after the stage samples."""
    rows = bag_completeness(folder)
    assert '/positioner/sensors' in rows and '/positioner/state' in rows, rows
    key = 'missing' if lockstep else 'lost'
    lost = {topic: row for topic, row in rows.items() if row[key] or row.get('lost', 0)}
    assert not lost, f'samples missing in {folder}/bag: {lost}'


def processes_mentioning(text: str) -> list[int]:
    """Pids of live processes whose command line contains ``text``."""
    found = []
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            cmdline = (proc / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
            state = (proc / 'stat').read_text().split(') ', 1)[1][0]
        except OSError:
            continue
        if text in cmdline and state != 'Z':
            found.append(int(proc.name))
    return found
