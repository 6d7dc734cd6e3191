"""The coil-force monitor: a coil whose current makes no force (a short), from the model's
force residual, in the batch closed loop of the cores (lab plant, kinematic estimator, ASMC).

A shorted coil carries its current (the simulator's read-back shows it, so the read-back test
stays silent); each run shorts one coil at ``ONSET_S`` in a 1 mm, 0.25 Hz sine along the
coil's own axis (y for the vertical coils), then :class:`CoilFailover` re-allocates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import numpy as np
import numpy.typing as npt
import pytest

from positioner_control.control import make_controller
from positioner_control.control.coil_failover import CoilExclusion, CoilFailover
from positioner_control.errors import ConfigError
from positioner_control.estimation import PoseEstimator
from positioner_control.estimation.coil_force_monitor import (
    CoilForceMonitor,
    CoilForceMonitorConfig,
)
from positioner_control.trajectory import steady_sine
from positioner_description import COIL_NAMES, Stage, coil_wrench_matrix, load_stage
from positioner_driver.coil_monitor import CoilMonitor
from positioner_sim import (
    CoilFault,
    SimConfig,
    Simulator,
    WrenchDisturbance,
    equilibrium_currents,
)

FloatArray = npt.NDArray[np.float64]
RUN_S = 5.0
ONSET_S = 3.0
AFTER_S = 0.5
"""The errors after the switch are judged from this long after the onset."""


@dataclass(frozen=True)
class Run:
    errors: FloatArray
    """True pose minus setpoint per sample (n, 6)."""
    detections: list[tuple[int, float]]
    """(coil, time_s) of each flagged coil."""
    clearances: list[tuple[int, float]]
    """(coil, time_s) of each flag taken back."""


def closed_loop(
    stage: Stage,
    short: int = -1,
    axis: int = 1,
    seed: int = 1,
    disturbances: tuple[WrenchDisturbance, ...] = (),
    run_s: float = RUN_S,
) -> Run:
    pose = np.array(stage.operating_pose)
    faults = (CoilFault(short, ONSET_S, 'short'),) if short >= 0 else ()
    sim = Simulator(
        stage,
        SimConfig(
            seed=seed,
            initial_pose=tuple(pose),
            initial_currents=tuple(equilibrium_currents(stage, pose)),
            coil_faults=faults,
            disturbances=disturbances,
        ),
    )
    estimator = PoseEstimator(stage)
    controller = make_controller('asmc', stage)
    failover = CoilFailover(controller, CoilMonitor(), force_monitor=CoilForceMonitor(stage))
    wave = partial(steady_sine, stage.operating_pose, axis, 1e-3, 0.25)
    steps = int(round(run_s * 1000))
    errors = np.empty((steps, 6))
    sample = sim.sample()
    for k in range(steps):
        state = estimator.update(sample.distance, sample.status, sample.time_s)
        failover.observe(state.pose, state.valid, sample.time_s)
        out = controller.step(state.pose, state.velocity, wave(sample.time_s), state.valid)
        added = failover.added_currents()
        if added is not None:
            out = controller.with_added_currents(out, added)
        commanded = out.currents.copy()
        sample = sim.step(commanded)
        failover.update(commanded, sim.applied_currents, sample.time_s)
        errors[k] = sim.true_pose - wave(sample.time_s).pose
    return Run(errors, failover.detections, failover.clearances)


def _axis_of(coil: int) -> int:
    return 0 if COIL_NAMES[coil].startswith('x') else 1


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


@pytest.fixture(scope='module')
def healthy(stage: Stage) -> dict[int, Run]:
    return {axis: closed_loop(stage, axis=axis) for axis in (0, 1)}


@pytest.mark.parametrize('coil', range(8), ids=COIL_NAMES)
def test_a_shorted_coil_is_found_by_its_missing_force_and_left_out(
    stage: Stage, healthy: dict[int, Run], coil: int
) -> None:
    vertical = COIL_NAMES[coil].startswith('z')
    run = closed_loop(stage, short=coil, axis=_axis_of(coil))
    assert [k for k, _ in run.detections] == [coil]
    assert run.clearances == []  # the check after the switch confirms it
    delay_s = run.detections[0][1] - ONSET_S
    assert 0.0 < delay_s <= (0.015 if vertical else 0.4)
    after = slice(int((ONSET_S + AFTER_S) * 1000), None)
    reference = healthy[_axis_of(coil)].errors
    rms = np.sqrt(np.mean(run.errors[after, :3] ** 2, axis=0))
    healthy_rms = np.sqrt(np.mean(reference[after, :3] ** 2, axis=0))
    assert np.all(rms <= 2.0 * healthy_rms), (rms, healthy_rms)
    switch = slice(int(ONSET_S * 1000), int((ONSET_S + AFTER_S) * 1000))
    step_m = np.max(np.abs(run.errors[switch, :3] - reference[switch, :3]))
    assert step_m <= (12e-6 if vertical else 10e-6)  # vertical: 22 um without the give-back


@pytest.mark.parametrize(('axis', 'seed'), [(1, 0), (1, 2), (1, 3), (0, 2)])
def test_a_healthy_stage_raises_no_coil_force_flag(stage: Stage, axis: int, seed: int) -> None:
    assert closed_loop(stage, axis=axis, seed=seed).detections == []


@pytest.mark.parametrize(
    'wrench',
    [
        (0.0, 0.02, 0.0, 0.0, 0.0, 0.0),  # 20 mN sideways
        (0.0, 0.0, -0.05, 0.0, 0.0, 0.0),  # 5 g of load at the centre
        (0.0, 0.0, 0.0, 0.0, 0.0, 5e-4),  # a yaw torque
    ],
    ids=['fy', 'fz', 'tau_theta'],
)
def test_an_outside_force_step_is_not_taken_for_a_coil(
    stage: Stage, wrench: tuple[float, ...]
) -> None:
    push = WrenchDisturbance('step', wrench, start_s=ONSET_S)
    assert closed_loop(stage, disturbances=(push,)).detections == []


def test_an_outside_force_equal_to_a_coils_own_is_flagged_then_taken_back(
    stage: Stage,
) -> None:
    z1 = 4
    bias_wrench = coil_wrench_matrix(stage)[:, z1] * equilibrium_currents(stage)[z1]
    load = WrenchDisturbance('step', tuple(-bias_wrench), start_s=ONSET_S)
    run = closed_loop(stage, disturbances=(load,), run_s=6.5)
    assert [k for k, _ in run.detections] == [z1]
    assert [k for k, _ in run.clearances] == [z1]
    assert run.clearances[0][1] < 6.0
    after = run.errors[int(6.0 * 1000) :, :3]
    assert np.max(np.abs(after)) < 3e-6  # flying on eight coils again


def test_the_monitor_judges_only_in_flight_after_it_settled(stage: Stage) -> None:
    config = CoilForceMonitorConfig(settle_s=0.05)
    monitor = CoilForceMonitor(stage, config)
    hover = np.array(stage.operating_pose)
    monitor.apply(equilibrium_currents(stage, hover))
    on_stops = hover.copy()
    on_stops[2] = stage.travel_lower[2]
    unusable = ((on_stops, True, True), (hover, False, True), (hover, True, False))
    for pose, valid, applied in unusable:
        for _ in range(100):
            monitor.update(pose, valid, applied)
        assert not monitor.judging
    for _ in range(50):
        monitor.update(hover, True)
    assert not monitor.judging
    monitor.update(hover, True)
    assert monitor.judging
    assert not monitor.failed.any()


@pytest.mark.parametrize(
    ('change', 'message'),
    [
        ({'z_threshold': 0.0}, 'z_threshold'),
        ({'windows': ()}, 'windows'),
        ({'windows': ((1e-3, -1.0),)}, 'windows'),
        ({'min_missing': 1.2}, 'min_missing'),
        ({'delay_periods': 1.5}, 'delay_periods'),
        ({'settle_s': math.nan}, 'settle_s'),
    ],
)
def test_a_bad_monitor_setting_is_refused_with_its_name(
    change: dict[str, object], message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        CoilForceMonitorConfig(**change)  # type: ignore[arg-type]


def test_failed_coils_from_two_sources_are_left_out_together_and_cleared_apart(
    stage: Stage,
) -> None:
    exclusion = CoilExclusion(make_controller('asmc', stage))
    y1 = np.array([k == 2 for k in range(8)])
    z1 = np.array([k == 4 for k in range(8)])
    assert exclusion.set_failed(y1, 'y1 open (read-back)', 'driver')
    assert exclusion.set_failed(z1, 'z1 makes no force', 'force')
    assert exclusion.excluded.tolist() == (y1 | z1).tolist()
    assert 'y1 open' in exclusion.reason and 'z1 makes no force' in exclusion.reason
    exclusion.set_failed(np.zeros(8, dtype=np.bool_), '', 'driver')
    assert exclusion.failed.tolist() == z1.tolist()
    assert 'y1' not in exclusion.failure_reason
