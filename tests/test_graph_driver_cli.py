"""The user path ``positioner run z_ramp --stage driver --clock realtime``, end to end.

By default the runner starts the loop host (driver with the sim backend, pose_estimator and
controller in one process, one loop thread) + trajectory + recorder; ``--topology processes``
starts each node as its own process. Either way it waits until the driver applies the
controller's commands (the trajectory starts then) and fails the run if the driver leaves ARMED
while it runs (watchdog or sensor fault). At the end the loop host lands the platen when it is
stopped; with processes the runner stops the loop's nodes first so that the driver's watchdog
lands it before the driver itself stops. Rate: the driver stage default
(``graph.DRIVER_RATE_HZ``).
"""

from __future__ import annotations

import pytest
import yaml

from positioner_bringup.graph import DRIVER_RATE_HZ, DRIVER_WATCHDOG_S, LOOP_PRIORITY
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


LANDINGS = {
    'default': ('loop.log', 'land requested'),  # the loop host lands when it is stopped
    'processes': ('driver.log', 'watchdog: no command for {periods} periods'),
}
"""Per topology: the log holding the driver's state changes, and why it landed at the end."""


@pytest.mark.parametrize('topology', LANDINGS)
def test_z_ramp_on_the_driver_stage_levitates_ramps_holds_and_lands(topology: str) -> None:
    options = [] if topology == 'default' else ['--topology', topology]
    result = positioner(
        'run',
        'z_ramp',
        '--stage',
        'driver',
        '--clock',
        'realtime',
        *options,
        '--runs-dir',
        str(artifact_dir(f'driver-z-ramp-{topology}')),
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
    log_name, landing = LANDINGS[topology]
    log = (folder / 'logs' / log_name).read_text()
    changes = [
        line.split(STATE_LOG, 1)[1].strip() for line in log.splitlines() if STATE_LOG in line
    ]
    params = yaml.safe_load((folder / 'logs' / 'parameters.yaml').read_text())
    driver = params['driver']['ros__parameters']
    assert driver['rate_hz'] == DRIVER_RATE_HZ
    assert driver['watchdog_periods'] == round(DRIVER_WATCHDOG_S * DRIVER_RATE_HZ)
    # the loop ran under SCHED_FIFO, or the OS refused it with a reason (no rtprio limit)
    assert (
        f'driver loop thread: SCHED_FIFO real-time priority {LOOP_PRIORITY}' in log
        or f'driver loop thread: realtime_priority {LOOP_PRIORITY} not applied' in log
    ), log
    # armed once, then only the controlled landing at the end: ramp, zero
    assert changes[-3:] == [
        'DISARMED -> ARMED',
        f'ARMED -> LANDING: {landing.format(periods=driver["watchdog_periods"])}',
        'LANDING -> DISARMED',
    ], changes
