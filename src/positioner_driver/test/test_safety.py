"""Every rule of the safety supervisor, on the stage description's limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from positioner_description import Stage
from positioner_driver.errors import SafetyError
from positioner_driver.safety import DriverState, SafetyConfig, SafetySupervisor

PERIOD_S = 1e-3


def armed(stage: Stage, **kwargs: float) -> SafetySupervisor:
    config = SafetyConfig.from_stage(stage, PERIOD_S, **kwargs)  # type: ignore[arg-type]
    supervisor = SafetySupervisor(config)
    supervisor.step(True)
    supervisor.arm()
    return supervisor


def run_to_target(supervisor: SafetySupervisor, command: np.ndarray, periods: int) -> np.ndarray:
    out = np.zeros(8)
    for _ in range(periods):
        supervisor.submit(command)
        out = supervisor.step(True)
    return out


@pytest.mark.parametrize('value', [0.7, -3.0, 1e6])
def test_each_coil_current_is_clamped_to_the_limit(stage: Stage, value: float) -> None:
    supervisor = armed(stage)
    command = np.zeros(8)
    command[4] = value
    out = run_to_target(supervisor, command, 200)
    assert abs(out[4]) == pytest.approx(stage.coils.current_limit_a)
    assert supervisor.clamped_commands == 200


@pytest.mark.parametrize('coil', range(8))
def test_each_coil_changes_at_most_the_slew_limit_per_period(stage: Stage, coil: int) -> None:
    supervisor = armed(stage)
    command = np.zeros(8)
    command[coil] = 0.3
    previous = np.zeros(8)
    step = stage.coils.slew_limit_a_s * PERIOD_S
    for _ in range(int(0.3 / step) + 3):
        supervisor.submit(command)
        out = supervisor.step(True)
        assert np.all(np.abs(out - previous) <= step + 1e-12)
        previous = out
    assert out[coil] == pytest.approx(0.3)


def test_total_coil_power_is_scaled_below_the_limit_keeping_direction(stage: Stage) -> None:
    supervisor = armed(stage)
    command = np.full(8, 0.45)
    out = run_to_target(supervisor, command, 500)
    power = stage.coils.resistance_ohm * float(out @ out)
    assert power == pytest.approx(stage.coils.total_power_limit_w, rel=1e-9)
    assert np.allclose(out / np.linalg.norm(out), command / np.linalg.norm(command))


@pytest.mark.parametrize(
    'bad',
    [
        [math.nan] + [0.0] * 7,
        [math.inf] + [0.0] * 7,
        [0.0] * 7,
        [0.0] * 9,
        'x',
        None,
    ],
)
def test_malformed_commands_are_rejected_and_the_last_output_is_held(
    stage: Stage, bad: object
) -> None:
    supervisor = armed(stage)
    good = np.full(8, 0.05)
    held = run_to_target(supervisor, good, 10)
    assert not supervisor.submit(bad)  # type: ignore[arg-type]
    out = supervisor.step(True)
    assert np.allclose(out, held, rtol=0.0, atol=1e-12)
    assert supervisor.rejected_commands == 1


@pytest.mark.parametrize('periods', [1, 5, 20])
def test_watchdog_starts_a_landing_after_exactly_n_periods_without_command(
    stage: Stage, periods: int
) -> None:
    supervisor = armed(stage, watchdog_periods=periods)
    run_to_target(supervisor, np.full(8, 0.05), 50)
    for _ in range(periods - 1):
        supervisor.step(True)
        assert supervisor.state == DriverState.ARMED
    supervisor.step(True)
    assert supervisor.state == DriverState.LANDING
    assert supervisor.watchdog_trips == 1


def test_landing_ramps_vertical_level_and_horizontal_to_zero_then_disarms(stage: Stage) -> None:
    supervisor = armed(stage, landing_duration_s=0.2)
    command = np.array([0.1, -0.1, 0.05, 0.0, 0.05, 0.07, 0.06, 0.04])
    run_to_target(supervisor, command, 100)
    supervisor.land()
    outputs = [supervisor.step(True) for _ in range(260)]
    vertical = np.array([o[4:] for o in outputs])
    assert np.all(np.array([o[:4] for o in outputs])[5:] == 0.0)
    assert np.ptp(vertical[10:], axis=1).max() < 1e-12  # level descent
    assert np.all(np.diff(vertical[10:, 0]) <= 1e-12)  # monotonic ramp down
    assert supervisor.state == DriverState.DISARMED
    assert not np.any(outputs[-1])


@pytest.mark.parametrize('state_change', ['disarm', 'never_armed', 'fault'])
def test_outputs_are_exactly_zero_whenever_not_armed(stage: Stage, state_change: str) -> None:
    supervisor = armed(stage)
    run_to_target(supervisor, np.full(8, 0.05), 20)
    if state_change == 'disarm':
        supervisor.disarm()
    elif state_change == 'never_armed':
        supervisor = SafetySupervisor(SafetyConfig.from_stage(stage, PERIOD_S))
    else:
        supervisor.fault('test', land=False)
    assert not supervisor.submit(np.full(8, 0.05))
    assert not np.any(supervisor.step(True))


def test_a_sensor_fault_lands_then_latches_fault_and_blocks_arming(stage: Stage) -> None:
    supervisor = armed(stage, landing_duration_s=0.05)
    run_to_target(supervisor, np.full(8, 0.05), 20)
    supervisor.step(False, 's3 STALE')
    assert supervisor.state == DriverState.LANDING
    for _ in range(100):
        supervisor.step(False, 's3 STALE')
    assert supervisor.state == DriverState.FAULT
    assert 's3 STALE' in supervisor.fault_reason
    with pytest.raises(SafetyError, match='s3 STALE'):
        supervisor.arm()
    supervisor.step(True)
    supervisor.arm()
    assert supervisor.state == DriverState.ARMED and supervisor.fault_reason == ''


def test_arming_during_a_landing_is_refused(stage: Stage) -> None:
    supervisor = armed(stage)
    run_to_target(supervisor, np.full(8, 0.05), 20)
    supervisor.land()
    with pytest.raises(SafetyError, match='landing'):
        supervisor.arm()


# -- rule 8: arming when the command stream is steady ---------------------------------------
def _pending(stage: Stage, periods: int) -> SafetySupervisor:
    s = SafetySupervisor(SafetyConfig.from_stage(stage, PERIOD_S))
    s.step(True)  # a good sensor sample
    s.arm_when_steady(periods)
    return s


def test_arming_when_steady_waits_with_zero_outputs_while_no_command_comes(stage: Stage) -> None:
    s = _pending(stage, 10)
    for _ in range(100):
        assert not np.any(s.step(True))
    assert s.state == DriverState.DISARMED and s.arm_pending


def test_arming_when_steady_arms_after_exactly_the_asked_periods_of_commands(stage: Stage) -> None:
    s = _pending(stage, 10)
    for k in range(10):
        assert not s.submit(np.full(8, 0.01))  # not a target while waiting
        assert not np.any(s.step(True))
        assert s.state == (DriverState.ARMED if k == 9 else DriverState.DISARMED)
    assert not s.arm_pending and s.rejected_commands == 0
    assert s.submit(np.full(8, 0.01))  # now a target
    assert np.any(s.step(True))


@pytest.mark.parametrize(('gap', 'armed_after'), [(3, 10), (4, 19)])
def test_a_gap_longer_than_the_steady_limit_restarts_the_count(
    stage: Stage, gap: int, armed_after: int
) -> None:
    """5 periods with commands, ``gap`` without, then commands until armed (needs 10): a
    gap of up to 3 periods still counts as steady, a longer one starts the count again."""
    s = _pending(stage, 10)
    periods = 0
    for k in range(40):
        if not 5 <= k < 5 + gap:
            s.submit(np.zeros(8))
        s.step(True)
        periods += 1
        if s.state == DriverState.ARMED:
            break
    assert periods == armed_after


def test_disarm_and_invalid_commands_do_not_arm_a_pending_supervisor(stage: Stage) -> None:
    s = _pending(stage, 3)
    for _ in range(5):
        s.submit(np.full(8, np.nan))
        s.step(True)
    assert s.state == DriverState.DISARMED
    s.disarm()
    for _ in range(5):
        s.submit(np.zeros(8))
        s.step(True)
    assert s.state == DriverState.DISARMED and not s.arm_pending


def test_arming_when_steady_waits_for_good_sensors(stage: Stage) -> None:
    s = _pending(stage, 2)
    for _ in range(5):
        s.submit(np.zeros(8))
        s.step(False, 'z1 OUT_OF_RANGE')
    assert s.state == DriverState.DISARMED and s.arm_pending
    s.submit(np.zeros(8))
    s.step(True)
    assert s.state == DriverState.ARMED
