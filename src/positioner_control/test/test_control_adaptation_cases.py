"""Adaptation cases (docs/control.md, "Adaptation cases"): plant changes during the run.

Closed loop at 1 kHz, simulator (default lab plant, plant schedule) + pose estimator, as
``python -m bench adaptation``, shortened. What the bench claims and these runs check:

* the adaptive laws of A0, B_d0 and B_u0 (Gamma_1..3) at their defaults leave the transient
  after a change as it is without them (only W_c0 acts, as an integrator);
* the B_u0 law raised 100x with its leak lowered alike learns the loaded platen's gain and
  shortens the payload's transient;
* a +30 % payload drops the platen onto its stops whatever the law (the peak is the fall),
  and the ASMC lifts it back sooner than the pole-placed PID at the same hold noise.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_control.estimation import PoseEstimator
from positioner_description import Stage, load_stage
from positioner_sim import PlantChange, SimConfig, Simulator, equilibrium_currents

CHANGE_S = 3.0
SETTLE_S = 1.0
DEFAULTS = ControllerConfig()
WITHOUT_LAWS = DEFAULTS.replaced(gamma_a=(0.0,) * 6, gamma_bd=(0.0,) * 6, gamma_bu=(0.0,) * 6)
RAISED_BU = DEFAULTS.replaced(
    gamma_bu=tuple(100.0 * v for v in DEFAULTS.gamma_bu),
    sigma_bu=tuple(v / 100.0 for v in DEFAULTS.sigma_bu),
)


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


@pytest.fixture(scope='module')
def estimator(stage: Stage) -> PoseEstimator:
    return PoseEstimator(stage)


def _errors(
    stage: Stage,
    estimator: PoseEstimator,
    kind: str,
    config: ControllerConfig,
    change: PlantChange,
    sine: bool,
    after_s: float,
    seed: int = 1,
    keep: list[object] | None = None,
) -> np.ndarray:
    """True pose - setpoint (n, 6) [m, rad] from CHANGE_S on; the controller into ``keep``."""
    pose = np.array(stage.operating_pose)
    sim = Simulator(
        stage,
        SimConfig(
            seed=seed,
            initial_pose=tuple(pose),
            initial_currents=tuple(equilibrium_currents(stage, pose)),
            plant_changes=(change,),
        ),
    )
    estimate = copy.deepcopy(estimator)
    controller = make_controller(kind, stage, config)
    if keep is not None:
        keep.append(controller)
    omega = 2.0 * math.pi * 0.25
    steps = int(round((CHANGE_S + after_s) * 1000))
    errors = np.empty((steps, 6))
    sample = sim.sample()

    def target(t: float) -> SetpointSample:
        p, v, a = pose.copy(), np.zeros(6), np.zeros(6)
        if sine:
            p[1] += 1e-3 * math.sin(omega * t)
            v[1] = 1e-3 * omega * math.cos(omega * t)
            a[1] = -1e-3 * omega**2 * math.sin(omega * t)
        return SetpointSample(p, v, a)

    for k in range(steps):
        est = estimate.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, target(sample.time_s), est.valid)
        sample = sim.step(out.currents)
        errors[k] = sim.true_pose - target(sample.time_s).pose
    return errors[int(CHANGE_S * 1000) :]


@pytest.mark.parametrize(
    ('change', 'sine', 'axis'),
    [
        (PlantChange('viscous_damping', 2.0, CHANGE_S), True, 1),
        (PlantChange('mass', 1.3, CHANGE_S, ramp_s=1.0), False, 2),
    ],
    ids=['damping_x2_in_the_sine', 'payload_over_1_s_holding'],
)
def test_the_a_bd_and_bu_laws_leave_the_transient_after_a_plant_change_as_it_was(
    stage: Stage, estimator: PoseEstimator, change: PlantChange, sine: bool, axis: int
) -> None:
    with_laws = _errors(stage, estimator, 'asmc', DEFAULTS, change, sine, 2.0)[:, axis]
    without = _errors(stage, estimator, 'asmc', WITHOUT_LAWS, change, sine, 2.0)[:, axis]
    peak = float(np.max(np.abs(without)))
    assert peak > 1.5e-6  # the change moves the platen beyond the noise (0.5 um)
    assert float(np.max(np.abs(with_laws))) == pytest.approx(peak, rel=0.03)
    assert float(np.sum(np.abs(with_laws))) == pytest.approx(np.sum(np.abs(without)), rel=0.03)


@pytest.mark.parametrize('seed', [1, 2])
def test_a_payload_lands_the_platen_under_any_law_and_the_asmc_lifts_it_back_sooner(
    stage: Stage, estimator: PoseEstimator, seed: int
) -> None:
    change = PlantChange('mass', 1.3, CHANGE_S)
    recovery, peaks = {}, {}
    for kind in ('asmc', 'pid_aw'):
        z = _errors(stage, estimator, kind, DEFAULTS, change, False, 2.5, seed)[:, 2]
        peaks[kind] = float(np.max(np.abs(z)))
        recovery[kind] = float(np.flatnonzero(np.abs(z) > 10e-6)[-1] + 1) / 1000.0
    low = float(stage.operating_pose[2])
    assert peaks['asmc'] == pytest.approx(peaks['pid_aw'], rel=0.01)
    assert peaks['asmc'] > 0.95 * low  # down on the stops (z = 0), not caught in the air
    assert recovery['asmc'] < 0.6 * recovery['pid_aw']


@pytest.mark.parametrize('seed', [1, 2])
def test_a_raised_bu_law_learns_the_loaded_platens_gain_and_shortens_its_transient(
    stage: Stage, estimator: PoseEstimator, seed: int
) -> None:
    change = PlantChange('mass', 1.3, CHANGE_S)
    kept: list[object] = []
    raised = _errors(stage, estimator, 'asmc', RAISED_BU, change, False, 1.5, seed, kept)[:, 2]
    default = _errors(stage, estimator, 'asmc', DEFAULTS, change, False, 1.5, seed)[:, 2]
    adaptation = kept[0].adaptation  # type: ignore[attr-defined]
    learnt = adaptation.estimates.bu0[2] / adaptation.nominal.bu0[2]
    assert learnt == pytest.approx(1.0 / 1.3, rel=0.08)
    assert np.sum(np.abs(raised)) < 0.9 * np.sum(np.abs(default))
