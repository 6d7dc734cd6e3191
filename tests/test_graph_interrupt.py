"""Ctrl-C (SIGINT) or SIGTERM during ``positioner run`` stops every child and closes the bag."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from positioner_bringup.bag.reader import open_bag
from tests.graph_helpers import REPO, artifact_dir, processes_mentioning

pytestmark = pytest.mark.ros


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_interrupting_a_run_leaves_no_child_and_a_readable_bag(sig: signal.Signals) -> None:
    runs = artifact_dir(f'interrupt-{sig.name}')
    proc = subprocess.Popen(['positioner', 'run', 'y_sine', '--runs-dir', str(runs)],
                            cwd=REPO, env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 90.0
        children: list[int] = []
        while time.monotonic() < deadline and proc.poll() is None:
            children = processes_mentioning(str(runs))
            bag_dir = next(runs.glob('*/bag'), None)
            if len(children) >= 5 and bag_dir is not None and (bag_dir / 'bag.mcap').exists():
                break
            time.sleep(0.2)
        assert proc.poll() is None, proc.communicate()[0]
        assert len(children) >= 5, f'expected 5 node processes, found {children}'
        time.sleep(2.0)  # mid-run
        proc.send_signal(sig)
        output, _ = proc.communicate(timeout=60.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, output
    assert 'Traceback' not in output, output
    assert processes_mentioning(str(runs)) == []
    for pid in children:
        assert not os.path.exists(f'/proc/{pid}') or \
            open(f'/proc/{pid}/stat').read().split(') ', 1)[1][0] == 'Z'
    bag = open_bag(next(runs.glob('*/bag')))
    assert not bag.problems, bag.problems
    assert bag.topics['/positioner/sensors'].message_count > 0
