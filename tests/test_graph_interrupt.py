"""Ctrl-C (SIGINT) or SIGTERM during ``positioner run`` stops every child and closes the bag."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import time

import pytest

from positioner_bag.reader import open_bag
from tests.graph_helpers import REPO, artifact_dir, processes_mentioning

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_interrupting_a_run_leaves_no_child_and_a_readable_bag(sig: signal.Signals) -> None:
    runs = artifact_dir(f'interrupt-{sig.name}')
    log = runs / 'cli-output.txt'
    with log.open('w') as out:
        proc = subprocess.Popen(
            ['positioner', 'run', 'y_sine', '--runs-dir', str(runs)],
            cwd=REPO,
            env=dict(os.environ),
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
        )
    try:
        deadline = time.monotonic() + 90.0
        children: list[int] = []
        while time.monotonic() < deadline and proc.poll() is None:
            match = re.findall(r't = +([0-9.]+) /', log.read_text())
            if match and float(match[-1]) > 0.5:  # mid-run: the loop is going
                children = processes_mentioning(str(runs))
                break
            time.sleep(0.2)
        assert proc.poll() is None, log.read_text()
        assert len(children) >= 5, f'expected 5 node processes, found {children}'
        proc.send_signal(sig)
        proc.wait(timeout=60.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    output = log.read_text()
    assert proc.returncode == 130, output
    assert 'Traceback' not in output, output
    assert processes_mentioning(str(runs)) == []
    for pid in children:
        assert (
            not os.path.exists(f'/proc/{pid}')
            or open(f'/proc/{pid}/stat').read().split(') ', 1)[1][0] == 'Z'
        )
    bag = open_bag(next(runs.glob('*/bag')))
    assert not bag.problems, bag.problems
    assert bag.topics['/positioner/sensors'].message_count > 0
