"""The user path ``positioner run z_ramp --stage driver --clock realtime``, end to end.

The runner starts driver (sim backend) + pose_estimator + controller + trajectory + recorder
as processes, waits until the driver applies the controller's commands (the trajectory starts
then), fails the run if the driver leaves ARMED while it runs (watchdog or sensor fault), and
at the end stops the loop's nodes first so that the driver's watchdog lands the platen before
the driver itself stops. Rate: the driver stage default (``graph.DRIVER_RATE_HZ``).
"""

from __future__ import annotations

import pytest
import yaml

from positioner_bringup.graph import DRIVER_RATE_HZ, DRIVER_WATCHDOG_S
from positioner_control.trajectory.presets import PAPER_METRICS
from positioner_driver.safety import STATE_LOG
from tests.graph_helpers import (
    artifact_dir,
    assert_bag_holds_every_sample,
    metric,
    positioner,
    run_folder,
)

pytestmark = pytest.mark.ros

Z_HOLD_TOLERANCE_M = 25e-6
"""Steady-state z error (truth) of the hold; measured 1.5-9.7 um (docs/driver.md)."""


def test_z_ramp_on_the_driver_stage_levitates_ramps_holds_and_lands() -> None:
    result = positioner(
        'run',
        'z_ramp',
        '--stage',
        'driver',
        '--clock',
        'realtime',
        '--runs-dir',
        str(artifact_dir('driver-z-ramp')),
        timeout_s=180,
    )
    folder = run_folder(result)  # exit 0: the driver stayed ARMED for the whole run
    print(result.stdout)
    # every sample published reached the bag (the loop starts after the driver samples, stops
    # before its landing and acts on the newest sample: ends and skipped samples are no losses)
    assert_bag_holds_every_sample(folder, lockstep=False)
    assert metric(folder, 'z_steady_state_error_max', 'truth') < Z_HOLD_TOLERANCE_M
    hover = metric(folder, 'hover_coil_power', 'truth')
    paper = PAPER_METRICS['z_ramp']['hover_power_w']
    assert abs(hover - paper) < 0.1 * paper, f'hover power {hover} W vs paper {paper} W'
    log = (folder / 'logs' / 'driver.log').read_text()
    changes = [
        line.split(STATE_LOG, 1)[1].strip() for line in log.splitlines() if STATE_LOG in line
    ]
    params = yaml.safe_load((folder / 'logs' / 'parameters.yaml').read_text())
    driver = params['driver']['ros__parameters']
    assert driver['rate_hz'] == DRIVER_RATE_HZ
    assert driver['watchdog_periods'] == round(DRIVER_WATCHDOG_S * DRIVER_RATE_HZ)
    # armed once, then only the controlled landing at the end: watchdog, ramp, zero
    assert changes[-3:] == [
        'DISARMED -> ARMED',
        f'ARMED -> LANDING: watchdog: no command for {driver["watchdog_periods"]} periods',
        'LANDING -> DISARMED',
    ], changes
