"""The runner names a failed node's reason from its log in one line."""

from __future__ import annotations

import pytest

from positioner_bringup.graph_run import failure_reason

DRIVER_LOG = """[INFO] [1797580315.1] [pose_estimator]: ready: pose estimator
[ERROR] [1797580315.4] [driver]: configure failed: parameter calibration_file is required
[ERROR] [1797580315.5] [loop]: autostart: configure failed; staying unconfigured
loop ready: driver, pose_estimator, controller, loop
"""

TRACEBACK_LOG = """Traceback (most recent call last):
  File "sim_node.py", line 10, in main
    node = SimNode()
positioner_sim.errors.ConfigError: initial_pose: expected 6 numbers, got 3
"""


@pytest.mark.parametrize(
    ('log', 'reason'),
    [
        (DRIVER_LOG, 'driver: configure failed: parameter calibration_file is required'),
        (
            TRACEBACK_LOG,
            'positioner_sim.errors.ConfigError: initial_pose: expected 6 numbers, got 3',
        ),
        (
            '[ERROR] [1.0] [trajectory]: rejected before moving: outside the travel\n',
            'trajectory: rejected before moving: outside the travel',
        ),
        ('[INFO] [1.0] [sim]: waiting for peers\n', 'sim: waiting for peers'),
        ('', 'nothing logged'),
    ],
)
def test_the_reason_is_the_first_configure_failure_else_the_last_error_line(
    log: str, reason: str
) -> None:
    assert failure_reason(log) == reason
