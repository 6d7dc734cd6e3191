"""The compiled control law equals its numpy oracle (and its own interpreted Python).

Every law runs the same random sequence of states, setpoints, freezes and invalid samples
through :class:`Controller` (kernel) and :class:`ControllerOracle` (numpy); each output and
the internal state (estimates, PID integrator) must agree to 1e-12 of the array's largest
magnitude, flags exactly. The sequences are made to pass through every regime: demand met,
current limit, power limit, frozen adaptation, the B_u0 projection and the PID clamp (counted,
so a sequence that misses one fails).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import positioner_control
import positioner_description
from positioner_control.control import (
    ControllerConfig,
    ControlOutput,
    SetpointSample,
    ShaperLimits,
    make_controller,
)
from positioner_control.control.controller import Controller
from positioner_control.control.warm import warm_up
from positioner_control.errors import AllocationError
from positioner_control.reference import ControllerOracle
from positioner_description import Stage, load_stage
from positioner_runtime.jit import HAVE_NUMBA, run_interpreted

FloatArray = npt.NDArray[np.float64]
RTOL = 1e-12
ARRAYS = ('currents', 'virtual_control', 'wrench_command', 'tracking_error', 'sliding_surface')
# Adversarial gains: fast B_u0 adaptation (hits the projection), a tight PID clamp
HARD = ControllerConfig().replaced(gamma_bu=2e5, pid_integral_limit=2e-6)


@dataclass(frozen=True)
class Sample:
    """One step's inputs."""

    pose: FloatArray
    velocity: FloatArray
    setpoint: SetpointSample
    valid: bool
    frozen: bool
    applied: bool = True


def samples(stage: Stage, steps: int, seed: int) -> list[Sample]:
    """States around the operating pose whose spread cycles from quiet to far beyond the limits;
    every 9th step invalid or NaN, adaptation frozen in blocks, every 7th step not applied."""
    rng = np.random.default_rng(seed)
    spreads = (2e-6, 3e-5, 3e-4, 3e-3)
    out = []
    for k in range(steps):
        spread = spreads[(k // 25) % len(spreads)]
        pose = stage.operating_pose + rng.normal(0.0, spread, 6)
        velocity = rng.normal(0.0, 20.0 * spread, 6)
        valid = k % 9 != 4
        if k % 18 == 13:
            pose[k % 6] = np.nan  # valid=True but not finite: must count as invalid
        target = stage.operating_pose + rng.normal(0.0, spread, 6)
        setpoint = SetpointSample(target, rng.normal(0.0, spread, 6), rng.normal(0.0, 0.1, 6))
        frozen = (k // 40) % 3 == 2
        out.append(Sample(pose, velocity, setpoint, valid, frozen, applied=k % 7 != 3))
    return out


def _relative(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    scale = float(np.max(np.abs(b)))
    return float(np.max(np.abs(a - b))) / (scale if scale > 0.0 else 1.0)


def compare(out: ControlOutput, ref: ControlOutput) -> float:
    """Largest relative difference of the numbers; flags must be identical."""
    assert out.saturated == ref.saturated
    assert out.adaptation_frozen == ref.adaptation_frozen
    assert out.coil_saturated.tolist() == ref.coil_saturated.tolist()
    worst = max(_relative(getattr(out, name), getattr(ref, name)) for name in ARRAYS)
    return max(
        worst,
        _relative(out.saturation_scale, ref.saturation_scale),
        _relative(out.coil_power_w, ref.coil_power_w),
        _relative(out.estimate_norms, ref.estimate_norms),
    )


def _state_difference(a: Controller, b: Controller) -> float:
    fields = [(getattr(a.estimates, n), getattr(b.estimates, n)) for n in ('a0', 'bd0', 'bu0')]
    fields += [(a.estimates.wc0, b.estimates.wc0), (a._integral, b._integral)]
    return max(_relative(x, y) for x, y in fields)


def _reference_step(reference: Controller, sample: Sample) -> ControlOutput:
    # the kernel takes an invalid or non-finite state as zero, as the node always passed it
    finite = bool(np.all(np.isfinite(sample.pose)) and np.all(np.isfinite(sample.velocity)))
    valid = sample.valid and finite
    pose = sample.pose if valid else np.zeros(6)
    velocity = sample.velocity if valid else np.zeros(6)
    return reference.step(pose, velocity, sample.setpoint, valid, sample.applied)


def _unlimited(stage: Stage) -> ShaperLimits:
    return ShaperLimits(np.full(6, 1e9), np.full(6, 1e12), stage.travel_lower, stage.travel_upper)


def _low_power(stage: Stage) -> Stage:
    return replace(stage, coils=replace(stage.coils, total_power_limit_w=0.4))


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


@pytest.mark.parametrize('kind', ['asmc', 'smc', 'pid'])
@pytest.mark.parametrize('power_limit', ['stage', 'low'])
def test_the_compiled_step_matches_the_numpy_reference_in_every_regime(
    stage: Stage, kind: str, power_limit: str
) -> None:
    plant = stage if power_limit == 'stage' else _low_power(stage)
    # the law alone: limits no sample reaches, so the shaper passes every setpoint
    fast = make_controller(kind, plant, HARD, shaper_limits=_unlimited(plant))
    reference = ControllerOracle(kind, plant, HARD, 1e-3, _unlimited(plant))
    seen = dict.fromkeys(
        ('met', 'limited', 'power', 'coil', 'frozen', 'invalid', 'unapplied', 'clamp', 'low')
        + ('high',),
        0,
    )
    low, high = reference.adaptation.bu_gains[3:]  # the B_u0 projection's bounds
    worst = 0.0
    for sample in samples(plant, 1200, seed=len(kind) + len(power_limit)):
        fast.freeze(sample.frozen)
        reference.freeze(sample.frozen)
        out, ref = (
            fast.step(sample.pose, sample.velocity, sample.setpoint, sample.valid, sample.applied),
            (_reference_step(reference, sample)),
        )
        worst = max(worst, compare(out, ref), _state_difference(fast, reference))
        at_power_limit = abs(ref.coil_power_w - plant.coils.total_power_limit_w) < 1e-9
        seen['met' if not ref.saturated else 'limited'] += 1
        seen['power'] += ref.saturated and at_power_limit
        seen['coil'] += bool(np.any(ref.coil_saturated))
        seen['frozen'] += sample.frozen and ref.adaptation_frozen
        seen['invalid'] += not (sample.valid and np.all(np.isfinite(sample.pose)))
        seen['unapplied'] += not sample.applied and ref.adaptation_frozen
        seen['clamp'] += bool(np.any(np.abs(reference._integral) == HARD.pid_integral_limit[0]))
        seen['low'] += bool(np.any(reference.estimates.bu0 == low))
        seen['high'] += bool(np.any(reference.estimates.bu0 == high))
    assert worst <= RTOL
    needed = ['met', 'limited', 'power', 'frozen', 'invalid', 'unapplied']
    if power_limit == 'stage':  # the low limit leaves few unlimited steps to adapt or integrate
        needed += ['coil', *{'asmc': ['low', 'high'], 'smc': [], 'pid': ['clamp']}[kind]]
    assert all(seen[name] > 0 for name in needed), seen


def test_bias_currents_beyond_the_power_limit_raise_like_the_reference(stage: Stage) -> None:
    starved = replace(stage, coils=replace(stage.coils, total_power_limit_w=0.01))
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    messages = []
    for controller in (
        make_controller('asmc', starved),
        ControllerOracle('asmc', starved, ControllerConfig(), 1e-3),
    ):
        with pytest.raises(AllocationError) as error:
            controller.step(stage.operating_pose, np.zeros(6), setpoint)
        messages.append(str(error.value))
    assert messages[0] == messages[1] and 'power limit' in messages[0]


@pytest.mark.parametrize('kind', ['asmc', 'pid'])
def test_a_non_finite_state_gives_the_bias_currents_and_holds_the_estimates(
    stage: Stage, kind: str
) -> None:
    controller = make_controller(kind, stage)
    setpoint = SetpointSample.at_rest(stage.operating_pose)
    controller.step(stage.operating_pose + 1e-5, np.full(6, 1e-3), setpoint)
    theta, integral = controller.adaptation.packed.copy(), controller._integral.copy()
    pose = np.array(stage.operating_pose)
    pose[2] = np.inf
    out = controller.step(pose, np.full(6, 1e-3), setpoint, valid=True)
    assert np.array_equal(out.currents, controller.model.bias_currents)
    assert out.adaptation_frozen and not out.saturated
    assert np.array_equal(out.tracking_error, -setpoint.pose)  # taken as zero
    assert np.array_equal(controller.adaptation.packed, theta)
    assert np.array_equal(controller._integral, integral)


def test_warm_up_returns_the_kernels_it_compiled() -> None:
    names = warm_up()
    assert 'control_law_step' in names


_INTERPRETED = """
import json, sys
import numpy as np
from numba.core import config
from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_description import load_stage
job = json.load(sys.stdin)
stage = load_stage()
config_ = ControllerConfig().replaced(**job['gains'])
result = {'disabled': bool(config.DISABLE_JIT)}
for kind in ('asmc', 'smc', 'pid'):
    controller = make_controller(kind, stage, config_)
    rows = []
    for s in job['samples']:
        controller.freeze(s['frozen'])
        sp = SetpointSample(*(np.array(v) for v in s['setpoint']))
        out = controller.step(np.array(s['pose']), np.array(s['velocity']), sp, s['valid'])
        rows.append(out.currents.tolist() + out.sliding_surface.tolist()
                    + list(out.estimate_norms) + [out.saturation_scale, out.adaptation_frozen])
    result[kind] = rows
json.dump(result, sys.stdout)
"""


def _row(out: ControlOutput) -> list[float]:
    return [
        *out.currents.tolist(),
        *out.sliding_surface.tolist(),
        *out.estimate_norms,
        out.saturation_scale,
        float(out.adaptation_frozen),
    ]


def test_compiled_kernels_agree_with_the_interpreted_python(stage: Stage) -> None:
    assert HAVE_NUMBA, 'numba is required (ros2_ws/requirements-python.txt)'
    run = samples(stage, 150, seed=5)
    run = [s for s in run if np.all(np.isfinite(s.pose))]  # JSON has no NaN
    job = {
        'gains': {'gamma_bu': 2e5, 'pid_integral_limit': 2e-6},
        'samples': [
            {
                'pose': s.pose.tolist(),
                'velocity': s.velocity.tolist(),
                'setpoint': [
                    s.setpoint.pose.tolist(),
                    s.setpoint.velocity.tolist(),
                    s.setpoint.acceleration.tolist(),
                ],
                'valid': s.valid,
                'frozen': s.frozen,
            }
            for s in run
        ],
    }
    out = run_interpreted(
        _INTERPRETED, (positioner_control, positioner_description), stdin=json.dumps(job)
    )
    interpreted = json.loads(out)
    assert interpreted['disabled']
    limited = 0
    for kind in ('asmc', 'smc', 'pid'):
        controller = make_controller(kind, stage, HARD)
        rows = []
        for sample in run:
            controller.freeze(sample.frozen)
            out = controller.step(sample.pose, sample.velocity, sample.setpoint, sample.valid)
            rows.append(_row(out))
            limited += out.saturated
        compiled, python = np.array(rows), np.array(interpreted[kind])
        scale = np.max(np.abs(python), axis=0)
        difference = np.abs(compiled - python) / np.where(scale > 0.0, scale, 1.0)
        assert float(np.max(difference)) <= RTOL, kind
    assert limited > 0
