"""Tilt on seven coils: the psi / phi gains follow the ripple torque of the moved bias.

With a vertical coil open the weight and the zero moments fix the bias of the other three
(z1 open: z2 none, z3 and z4 twice the eight coils'), so the force ripple of the bias (a factor
``1 + r`` on each coil's force, the lab plant) doubles on the pair that carries it; Lambda and K
of that tilt axis scale by ``sqrt(2)`` (``control/allocation.py::bandwidth_scale``). The closed
loop is the batch loop of the cores (simulator on the lab plant, pose estimator, ASMC) on the
paper's Y sine, on seven coils from the start, against the healthy run of the same seed.
"""

from __future__ import annotations

import copy
import math
from functools import partial

import numpy as np
import numpy.typing as npt
import pytest

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_control.control.controller import Controller
from positioner_control.estimation import PoseEstimator
from positioner_control.trajectory import steady_sine
from positioner_description import COIL_NAMES, Stage, load_stage
from positioner_sim import CoilFault, SimConfig, Simulator, equilibrium_currents

FloatArray = npt.NDArray[np.float64]
RUN_S = 4.0
SETTLED_S = 1.0
SEED = 3
TILT_RATIO = 1.35
"""Most psi / phi RMS on seven coils over the healthy run's (1.6-1.8 with the eight coils'
gains, 1.05-1.2 with the scaled ones, seeds 1-4)."""
PSI, PHI = 3, 4
SCALED_AXIS = {4: PSI, 5: PSI, 6: PHI, 7: PHI}
"""Vertical coil -> the tilt axis whose coil pair then carries the whole bias."""


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


@pytest.fixture(scope='module')
def estimator(stage: Stage) -> PoseEstimator:
    return PoseEstimator(stage)


def _tilt_rms(stage: Stage, estimator: PoseEstimator, coil: int | None) -> FloatArray:
    """psi, phi, theta RMS true error [rad] of the Y sine, ``coil`` open and excluded from the
    start (None: eight healthy coils)."""
    pose = np.array(stage.operating_pose)
    controller = make_controller('asmc', stage)
    currents = equilibrium_currents(stage, pose)
    if coil is not None:
        controller.exclude_coils([coil])
        currents = controller.bias_currents
    faults = () if coil is None else (CoilFault(coil, 0.0),)
    sim = Simulator(
        stage,
        SimConfig(
            seed=SEED,
            initial_pose=tuple(pose),
            initial_currents=tuple(currents),
            coil_faults=faults,
        ),
    )
    est = copy.deepcopy(estimator)
    wave = partial(steady_sine, stage.operating_pose, 1, 1e-3, 0.25)  # y sine
    steps = int(round(RUN_S * 1000))
    errors = np.empty((steps, 3))
    sample = sim.sample()
    for k in range(steps):
        state = est.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(state.pose, state.velocity, wave(sample.time_s), state.valid)
        sample = sim.step(out.currents.copy())
        errors[k] = sim.true_pose[3:] - wave(sample.time_s).pose[3:]
    settled = errors[int(SETTLED_S * 1000) :]
    result: FloatArray = np.sqrt(np.mean(settled**2, axis=0))
    return result


@pytest.fixture(scope='module')
def healthy(stage: Stage, estimator: PoseEstimator) -> FloatArray:
    return _tilt_rms(stage, estimator, None)


@pytest.mark.parametrize('coil', range(8), ids=COIL_NAMES)
def test_only_the_tilt_axis_whose_pair_carries_the_whole_bias_gets_sqrt2_gains(
    stage: Stage, coil: int
) -> None:
    controller = make_controller('asmc', stage)
    assert controller.gain_scale.tolist() == [1.0] * 6
    controller.exclude_coils([coil])
    expected = np.ones(6)
    if coil in SCALED_AXIS:
        expected[SCALED_AXIS[coil]] = math.sqrt(2.0)
        bias = controller.bias_currents
        pair = [6, 7] if SCALED_AXIS[coil] == PSI else [4, 5]
        assert bias[pair] == pytest.approx([0.11, 0.11], rel=1e-9)  # twice the 55 mA
    np.testing.assert_allclose(controller.gain_scale, expected, rtol=1e-12)
    assert controller.config == ControllerConfig()  # the gains asked for stay as given


def _outputs(controller: Controller, stage: Stage) -> FloatArray:
    rng = np.random.default_rng(7)
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    rows = []
    for _ in range(50):
        pose = stage.operating_pose + rng.normal(0.0, 3e-6, 6)
        rows.append(controller.step(pose, rng.normal(0.0, 1e-4, 6), setpoint).currents.copy())
    return np.array(rows)


@pytest.mark.parametrize('coil', [4, 6], ids=['z1', 'z3'])
def test_gains_set_on_seven_coils_are_scaled_alike_and_eight_coils_restore_them(
    stage: Stage, coil: int
) -> None:
    config = ControllerConfig().replaced(lambda_gain=25.0, k_gain=30.0)
    before = make_controller('asmc', stage)
    before.configure(config)
    before.exclude_coils([coil])
    after = make_controller('asmc', stage)
    after.exclude_coils([coil])
    after.configure(config)
    assert after.config == config
    np.testing.assert_array_equal(_outputs(before, stage), _outputs(after, stage))
    restored = make_controller('asmc', stage, config)
    restored.exclude_coils([coil])
    restored.exclude_coils([])
    assert restored.gain_scale.tolist() == [1.0] * 6
    fresh = make_controller('asmc', stage, config)
    np.testing.assert_allclose(_outputs(restored, stage), _outputs(fresh, stage), atol=1e-15)


@pytest.mark.parametrize('coil', SCALED_AXIS, ids=[COIL_NAMES[c] for c in SCALED_AXIS])
def test_seven_coils_hold_psi_and_phi_within_1_35_times_the_healthy_rms(
    stage: Stage, estimator: PoseEstimator, healthy: FloatArray, coil: int
) -> None:
    rms = _tilt_rms(stage, estimator, coil)
    ratio = rms[:2] / healthy[:2]
    assert np.all(ratio <= TILT_RATIO), (rms * 1e6, healthy * 1e6)
    assert rms[2] <= 1.1 * healthy[2]  # theta (horizontal coils) untouched
