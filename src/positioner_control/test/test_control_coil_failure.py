"""Coil-failure tolerance: re-allocation over seven coils (eq. 6, 9), read-back detection, landing.

The closed loop is the batch loop of the cores (simulator on the lab plant, pose estimator,
ASMC) on the paper's Y sine (1 mm amplitude, 0.25 Hz); a coil opens mid-run and the
:class:`CoilFailover` sees the simulator's coil currents as the read-back. Each failed run is
compared with the healthy run of the same seed (the same sensor and plant noise).
"""

from __future__ import annotations

import copy
from functools import partial

import numpy as np
import numpy.typing as npt
import pytest

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_control.control.allocation import coil_mask, reduced_allocation
from positioner_control.control.coil_failover import CoilExclusion, CoilFailover
from positioner_control.errors import CoilFailureError
from positioner_control.estimation import PoseEstimator
from positioner_control.reference import ControllerOracle
from positioner_control.trajectory import steady_sine
from positioner_description import COIL_NAMES, Stage, load_stage
from positioner_driver.coil_monitor import CoilMonitor
from positioner_sim import CoilFault, SimConfig, Simulator, equilibrium_currents

FloatArray = npt.NDArray[np.float64]
FAULT_S = 1.0
RUN_S = 4.0
SETTLED_S = 0.5
SEED = 3
HORIZONTAL, VERTICAL = range(4), range(4, 8)


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


@pytest.fixture(scope='module')
def estimator(stage: Stage) -> PoseEstimator:
    return PoseEstimator(stage)


def _run(
    stage: Stage,
    estimator: PoseEstimator,
    faults: tuple[tuple[int, float], ...] = (),
    seconds: float = RUN_S,
) -> tuple[FloatArray, CoilFailover]:
    """The true errors (n, 6) of the Y sine with ``faults`` (coil, onset [s]) and a failover;
    stops at a landing."""
    pose = np.array(stage.operating_pose)
    sim = Simulator(
        stage,
        SimConfig(
            seed=SEED,
            initial_pose=tuple(pose),
            initial_currents=tuple(equilibrium_currents(stage, pose)),
            coil_faults=tuple(CoilFault(coil, start) for coil, start in faults),
        ),
    )
    est = copy.deepcopy(estimator)
    failover = CoilFailover(make_controller('asmc', stage), CoilMonitor())
    steps = int(round(seconds * 1000))
    errors = np.full((steps, 6), np.nan)
    sample = sim.sample()
    wave = partial(steady_sine, stage.operating_pose, 1, 1e-3, 0.25)  # y sine
    for k in range(steps):
        state = est.update(sample.distance, sample.status, sample.time_s)
        out = failover.controller.step(
            state.pose,
            state.velocity,
            wave(sample.time_s),
            state.valid,
        )
        commanded = out.currents.copy()
        sample = sim.step(commanded)
        errors[k] = sim.true_pose - wave(sample.time_s).pose
        failover.update(commanded, sim.applied_currents, sample.time_s)
        if failover.land_reason:
            break
    return errors, failover


@pytest.fixture(scope='module')
def healthy(stage: Stage, estimator: PoseEstimator) -> FloatArray:
    errors, failover = _run(stage, estimator)
    assert failover.detections == []  # no healthy coil flagged
    return errors


@pytest.mark.parametrize('coil', range(8), ids=COIL_NAMES)
def test_reduced_allocation_keeps_the_input_matrix_and_gives_the_dead_coil_no_current(
    stage: Stage, coil: int
) -> None:
    controller = make_controller('asmc', stage)
    wrench = controller._wrench_of_currents
    input_matrix = controller.model.input_matrix
    allocation = reduced_allocation(wrench, input_matrix, coil_mask([coil]))
    np.testing.assert_allclose(wrench @ allocation, input_matrix, atol=1e-12)
    assert np.all(allocation[coil] == 0.0)
    controller.exclude_coils([coil])
    assert controller.bias_currents[coil] == 0.0
    np.testing.assert_allclose(
        wrench @ controller.bias_currents, wrench @ controller.model.bias_currents, atol=1e-12
    )


def test_the_reduced_allocation_is_the_least_power_one(stage: Stage) -> None:
    controller = make_controller('asmc', stage)
    wrench, input_matrix = controller._wrench_of_currents, controller.model.input_matrix
    allocation = reduced_allocation(wrench, input_matrix, coil_mask([2]))
    rng = np.random.default_rng(11)
    null = np.linalg.svd(np.delete(wrench, 2, axis=1))[2][-1]  # the seven coils' null space
    for control in rng.normal(0.0, 0.1, (20, 6)):
        currents = np.delete(allocation @ control, 2)
        for sign in (-1.0, 1.0):
            other = currents + sign * 0.01 * null  # same wrench, other split
            assert currents @ currents < other @ other


@pytest.mark.parametrize(
    ('pair', 'axis'),
    [((0, 1), 'x'), ((2, 3), 'y'), ((4, 5), 'phi'), ((6, 7), 'psi'), ((0, 2), 'theta')],
)
def test_two_failed_coils_of_one_group_are_refused_naming_the_lost_axis(
    stage: Stage, pair: tuple[int, int], axis: str
) -> None:
    controller = make_controller('asmc', stage)
    controller.exclude_coils([pair[0]])
    before = controller.allocation.copy()
    with pytest.raises(CoilFailureError, match='uncontrollable') as error:
        controller.exclude_coils(list(pair))
    assert axis in str(error.value).split('cannot actuate')[1]
    assert np.array_equal(controller.allocation, before)
    assert controller.excluded_coils.tolist() == coil_mask([pair[0]]).tolist()


def test_one_coil_of_each_group_may_fail_together(stage: Stage) -> None:
    controller = make_controller('asmc', stage)
    controller.exclude_coils([2, 6])
    assert controller.excluded_coils.tolist() == coil_mask([2, 6]).tolist()
    controller.exclude_coils([])
    assert not controller.excluded_coils.any()


@pytest.mark.parametrize('bad', [[8], [-1], [1.5], ['y1']])
def test_a_bad_coil_index_is_refused_with_its_range(stage: Stage, bad: list[object]) -> None:
    with pytest.raises(CoilFailureError, match=r'0\.\.7|integer'):
        make_controller('asmc', stage).exclude_coils(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize('coil', range(8), ids=COIL_NAMES)
def test_the_compiled_step_matches_the_numpy_oracle_with_a_coil_excluded_mid_run(
    stage: Stage, coil: int
) -> None:
    config = ControllerConfig()
    fast = make_controller('asmc', stage, config)
    reference = ControllerOracle('asmc', stage, config, 1e-3)
    rng = np.random.default_rng(coil)
    worst, limited = 0.0, 0
    for k in range(240):
        if k == 80:
            fast.exclude_coils([coil])
            reference.exclude_coils([coil])
        spread = (2e-6, 3e-5, 3e-4, 3e-3)[(k // 20) % 4]
        pose = stage.operating_pose + rng.normal(0.0, spread, 6)
        velocity = rng.normal(0.0, 20.0 * spread, 6)
        setpoint = SetpointSample(
            stage.operating_pose + rng.normal(0.0, spread, 6), np.zeros(6), np.zeros(6)
        )
        out = fast.step(pose, velocity, setpoint)
        ref = reference.step(pose, velocity, setpoint)
        assert out.saturated == ref.saturated
        limited += ref.saturated and k >= 80
        for name in ('currents', 'virtual_control', 'wrench_command'):
            a, b = getattr(out, name), getattr(ref, name)
            worst = max(worst, float(np.max(np.abs(a - b))) / float(np.max(np.abs(b))))
        if k >= 80:
            assert out.currents[coil] == 0.0 and ref.currents[coil] == 0.0
    assert worst <= 1e-12
    assert limited > 0  # the limiting (eq. 13) ran on the seven coils too


@pytest.mark.parametrize('coil', range(8), ids=COIL_NAMES)
def test_a_coil_opening_mid_sine_is_detected_and_the_platen_tracks_within_twice_healthy(
    stage: Stage, estimator: PoseEstimator, healthy: FloatArray, coil: int
) -> None:
    errors, failover = _run(stage, estimator, ((coil, FAULT_S),))
    assert not failover.land_reason
    assert [c for c, _ in failover.detections] == [coil]
    detection_s = failover.detections[0][1] - FAULT_S
    assert detection_s <= (2e-3 if coil in VERTICAL else 30e-3)
    assert failover.controller.excluded_coils.tolist() == coil_mask([coil]).tolist()
    settled = slice(int(SETTLED_S * 1000), None)
    rms = np.sqrt(np.mean(errors[settled, :3] ** 2, axis=0))
    rms_healthy = np.sqrt(np.mean(healthy[settled, :3] ** 2, axis=0))
    assert np.all(rms <= 2.0 * rms_healthy), (rms, rms_healthy)
    switch = slice(int(FAULT_S * 1000), int((FAULT_S + 0.5) * 1000))
    assert np.max(np.abs(errors[switch, :3] - healthy[switch, :3])) <= 10e-6


@pytest.mark.parametrize(('first', 'second', 'axis'), [(2, 3, 'y'), (4, 5, 'phi')])
def test_a_second_failure_in_the_same_group_asks_to_land_with_the_lost_axis(
    stage: Stage, estimator: PoseEstimator, first: int, second: int, axis: str
) -> None:
    faults = ((first, FAULT_S), (second, FAULT_S + 0.3))
    errors, failover = _run(stage, estimator, faults, seconds=FAULT_S + 0.6)
    assert [c for c, _ in failover.detections] == [first, second]
    assert failover.detections[1][1] - (FAULT_S + 0.3) <= 0.1
    assert 'uncontrollable' in failover.land_reason and axis in failover.land_reason
    assert COIL_NAMES[first] in failover.land_reason and COIL_NAMES[second] in failover.land_reason
    # the allocation stays the seven-coil one until the stage lands
    assert failover.controller.excluded_coils.tolist() == coil_mask([first]).tolist()


def test_coil_exclusion_keeps_the_listed_and_the_failed_coils_and_refuses_a_lost_dof(
    stage: Stage,
) -> None:
    exclusion = CoilExclusion(make_controller('asmc', stage))
    exclusion.set_listed('x1')
    with pytest.raises(CoilFailureError, match='cannot actuate'):
        exclusion.set_listed('x1, x2')
    assert exclusion.excluded.tolist() == coil_mask([0]).tolist()
    assert exclusion.set_failed(coil_mask([6]), 'coil z3 open at t = 2.0 s')
    assert exclusion.excluded.tolist() == coil_mask([0, 6]).tolist()
    assert 'x1' in exclusion.reason and 'z3 open' in exclusion.reason
    assert not exclusion.set_failed(coil_mask([6, 7]))  # z3 and z4: psi lost
    assert exclusion.excluded.tolist() == coil_mask([0, 6]).tolist()
    assert 'psi' in exclusion.reason and 'must land' in exclusion.reason
