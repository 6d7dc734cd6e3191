"""Bumpless take-off on the driver stage: ``positioner run z_ramp --stage driver --clock realtime``
(the loop host, as ``ros2 launch`` runs it by default).

While the driver waits to arm (``arm_when_steady_s``, outputs at zero) the controller's
commands are not applied: it outputs the bias currents, neither adapts nor integrates, and
holds the pose it measures (``wait_for_driver_armed``). Arming then starts control from the
bias with nothing wound up and from where the platen is, so it lifts off without a sideways
jump. Measured from the bag: the true x / y pose (``/positioner/sim/true_state``) against the
setpoint the controller follows (its state minus its tracking error E, by sample index) over
the first seconds after the driver armed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from positioner_bag.arrays import topic_to_arrays
from positioner_driver.safety import DriverState
from tests.graph_helpers import artifact_dir, positioner, run_folder

pytestmark = pytest.mark.ros

TAKEOFF_WINDOW_S = 2.0
"""Time after arming over which the take-off is judged [s] (the ramp lifts off in it)."""
TAKEOFF_XY_TOLERANCE_M = 20e-6
"""Largest true x / y error against the controller's setpoint during take-off [m]."""

FloatArray = npt.NDArray[np.float64]


def _stamps(arrays: dict[str, npt.NDArray[np.int64]]) -> FloatArray:
    return arrays['header.stamp.sec'] + 1e-9 * arrays['header.stamp.nanosec']


def takeoff_xy_errors(bag: Path, window_s: float) -> FloatArray:
    """(n, 2) true x / y errors against the controller's setpoint, for the samples within
    ``window_s`` after the driver first reported ARMED."""
    stamp = ('header.stamp.sec', 'header.stamp.nanosec')
    status = topic_to_arrays(bag, '/positioner/driver/status', (*stamp, 'state'))
    armed = status['state'] == int(DriverState.ARMED)
    assert armed.any(), 'the driver never armed'
    armed_at = float(_stamps(status)[np.argmax(armed)])
    truth = topic_to_arrays(bag, '/positioner/sim/true_state', (*stamp, 'sample_index', 'pose'))
    state = topic_to_arrays(bag, '/positioner/state', ('sample_index', 'pose'))
    control = topic_to_arrays(
        bag, '/positioner/controller/status', ('sample_index', 'tracking_error')
    )
    estimated = dict(zip(state['sample_index'].tolist(), state['pose'], strict=True))
    setpoints = {
        int(index): estimated[int(index)] - error
        for index, error in zip(control['sample_index'], control['tracking_error'], strict=True)
        if int(index) in estimated
    }
    times = _stamps(truth)
    errors = [
        pose[:2] - setpoints[int(index)][:2]
        for t, index, pose in zip(times, truth['sample_index'], truth['pose'], strict=True)
        if armed_at <= t <= armed_at + window_s and int(index) in setpoints
    ]
    assert len(errors) > 100, f'{len(errors)} matched samples in the take-off window'
    return np.array(errors)


def test_take_off_on_the_driver_stage_stays_within_20_um_of_the_setpoint_in_x_and_y() -> None:
    result = positioner(
        'run',
        'z_ramp',
        '--stage',
        'driver',
        '--clock',
        'realtime',
        '--runs-dir',
        str(artifact_dir('driver-takeoff')),
        timeout_s=240,
    )
    folder = run_folder(result)
    errors = takeoff_xy_errors(folder / 'bag', TAKEOFF_WINDOW_S)
    worst = np.abs(errors).max(axis=0)
    print(f'take-off: max |x|, |y| error {worst[0] * 1e6:.1f}, {worst[1] * 1e6:.1f} um')
    assert worst.max() <= TAKEOFF_XY_TOLERANCE_M, f'max |x|, |y| error {worst} m'
