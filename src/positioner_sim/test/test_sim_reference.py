"""Regression: 2000 steps with every effect on reproduce recorded digests bit for bit.

The digests were recorded from the simulator before its per-step path was compiled into one
kernel (commit 18cc97e: numpy sensor chain, Python command checks); the faster step must give
the very same numbers -- trajectories, currents, readings, statuses, times, indices -- and so
must the ``ideal`` plant profile, the plant of that recording (no lab effects). A change of the
model (or of the random draws) makes these fail on purpose: re-record them then, and say so in
the commit. Also here: what the compiled step must keep -- a rejected command consumes no
random draws, handed-out readings stay as they were, the kernel's cache key follows its
sources, and ``warm_up`` leaves nothing to compile.
"""

from __future__ import annotations

import hashlib

import numpy as np
import numpy.typing as npt
import pytest

from positioner_description import Stage
from positioner_sim import (
    CoilFault,
    Mismatch,
    SensorFault,
    SimConfig,
    SimError,
    Simulator,
    WrenchDisturbance,
    dynamics,
    lab,
    sensing,
    simulator,
)

FloatArray = npt.NDArray[np.float64]
STEPS = 2000

EVERYTHING = dict(
    plant_profile='ideal',  # the plant of the recording: no lab effects
    seed=7,
    latency_samples=3,
    sensor_drift_m_s=(2e-6, 0.0, 0.0, 0.0, 0.0, 4e-3),  # sensor 5 drifts out of range
    sensor_faults=(
        SensorFault('dropout', 1, start_s=0.1, end_s=1.5, probability=0.2),
        SensorFault('spikes', 2, probability=0.1, amplitude_m=30e-6),
        SensorFault('spikes', 2, start_s=0.5, end_s=0.9, probability=0.5, amplitude_m=5e-6),
        SensorFault('stuck', 3, start_s=0.05, end_s=0.8),
        SensorFault('stuck', 4, start_s=1.2),
        SensorFault('dropout', 4, probability=0.05),
    ),
    coil_faults=(CoilFault(6, start_s=0.08), CoilFault(2, start_s=1.5), CoilFault(6, 1.0)),
    disturbances=(
        WrenchDisturbance('constant', (1e-3, 0.0, 0.0, 0.0, 0.0, 1e-5)),
        WrenchDisturbance('step', (0.0, -2e-3, 5e-3, 0.0, 0.0, 0.0), start_s=0.3),
        WrenchDisturbance('sine', (0.0, 0.0, 0.0, 2e-5, -1e-5, 0.0), 0.4, 7.0, 0.3),
    ),
    mismatch=Mismatch(mass_scale=1.1, damping_scale=0.9, k_u_scale=1.05),
)
QUIET = dict(plant_profile='ideal', seed=3, noise_rms_m=0.0, quantization_m=0.0)

RECORDED = {
    'everything': {
        'distance': '6f1862ead8551ca3',
        'status': '3e5a9f0e8c38cea0',
        'index': '4d99d14648af57c1',
        'time': '64713e0fe4c03cfa',
        'pose': '7626eee8965c32fd',
        'velocity': '325304108aad68ea',
        'currents': '02d5c3ce451e4029',
        'clipped': '37',
    },
    'quiet': {
        'distance': '4bbc281dedb0dd6c',
        'status': 'f90ba135ac55acdf',
        'index': '4d99d14648af57c1',
        'time': '64713e0fe4c03cfa',
        'pose': 'f421e920a07a0c4b',
        'velocity': 'a25b00c7bbf09a11',
        'currents': 'c2c3829d6caa3c9e',
        'clipped': '37',
    },
}
CHUNKS = (1, 7, 500, STEPS - 508)


def _commands(hover: FloatArray) -> FloatArray:
    cmds = 1.6 * hover + np.random.default_rng(5).normal(0.0, 3e-3, size=(STEPS, 8))
    cmds[::97, 3] = 0.7  # beyond the current limit: saturates
    cmds[::131, 0] = -0.9
    return cmds


def _digest(array: npt.ArrayLike) -> str:
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()[:16]


def _simulator(stage: Stage, hover: FloatArray, fields: dict[str, object]) -> Simulator:
    start: dict[str, object] = {'initial_pose': stage.operating_pose, 'initial_currents': hover}
    return Simulator(stage, SimConfig(**start, **fields))  # type: ignore[arg-type]


def _stepped(stage: Stage, hover: FloatArray, fields: dict[str, object]) -> dict[str, str]:
    sim = _simulator(stage, hover, fields)
    first = sim.sample()
    samples, poses, rates, currents = [first], [], [], []
    for cmd in _commands(hover):
        samples.append(sim.step(cmd))
        poses.append(sim.true_pose)
        rates.append(sim.true_velocity)
        currents.append(sim.applied_currents)
    return {
        'distance': _digest([s.distance for s in samples]),
        'status': _digest([s.status for s in samples]),
        'index': _digest([s.sample_index for s in samples]),
        'time': _digest([s.time_s for s in samples]),
        'pose': _digest(poses),
        'velocity': _digest(rates),
        'currents': _digest(currents),
        'clipped': str(sim.clipped_commands),
    }


def _batched(stage: Stage, hover: FloatArray, fields: dict[str, object]) -> dict[str, str]:
    sim = _simulator(stage, hover, fields)
    first = sim.sample()
    bounds = np.cumsum((0, *CHUNKS))
    cmds = _commands(hover)
    parts = [sim.run(cmds[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]

    def joined(name: str, *head: object) -> npt.NDArray[np.generic]:
        rows = [np.asarray(getattr(p, name)) for p in parts]
        return (
            np.concatenate([np.asarray(head, dtype=rows[0].dtype), *rows])
            if head
            else np.concatenate(rows)
        )

    return {
        'distance': _digest(joined('distance', first.distance)),
        'status': _digest(joined('status', first.status)),
        'index': _digest(joined('sample_index', first.sample_index)),
        'time': _digest(joined('time_s', first.time_s)),
        'pose': _digest(joined('true_pose')),
        'velocity': _digest(joined('true_velocity')),
        'currents': _digest(joined('applied_currents')),
        'clipped': str(sim.clipped_commands),
    }


def test_two_thousand_steps_with_every_effect_reproduce_the_recording(
    stage: Stage, hover_currents: FloatArray
) -> None:
    assert _stepped(stage, hover_currents, EVERYTHING) == RECORDED['everything']


def test_two_thousand_quiet_steps_reproduce_the_recording(
    stage: Stage, hover_currents: FloatArray
) -> None:
    assert _stepped(stage, hover_currents, QUIET) == RECORDED['quiet']


def test_the_same_run_in_uneven_batches_reproduces_the_recording(
    stage: Stage, hover_currents: FloatArray
) -> None:
    assert _batched(stage, hover_currents, EVERYTHING) == RECORDED['everything']


def test_a_rejected_command_changes_nothing(stage: Stage, hover_currents: FloatArray) -> None:
    cmds = _commands(hover_currents)[:300]
    plain = _simulator(stage, hover_currents, EVERYTHING).run(cmds)
    sim = _simulator(stage, hover_currents, EVERYTHING)
    first = sim.run(cmds[:100])
    for bad in (np.full(8, np.nan), np.zeros(7)):
        with pytest.raises(SimError):
            sim.step(bad)
    with pytest.raises(SimError):
        sim.run(np.vstack([cmds[100:110], np.full((1, 8), np.inf)]))
    steps = [sim.step(c) for c in cmds[100:]]
    np.testing.assert_array_equal(first.distance, plain.distance[:100])
    np.testing.assert_array_equal([s.distance for s in steps], plain.distance[100:])
    np.testing.assert_array_equal([s.status for s in steps], plain.status[100:])
    np.testing.assert_array_equal(sim.true_pose, plain.true_pose[-1])
    assert steps[-1].sample_index == 300


def test_step_readings_are_read_only_and_stay_as_returned(
    stage: Stage, hover_currents: FloatArray
) -> None:
    sim = _simulator(stage, hover_currents, EVERYTHING)
    samples = [sim.step(c) for c in _commands(hover_currents)[:600]]
    kept = [s.distance.copy() for s in samples]
    for _ in range(600):  # more blocks of readings and draws
        sim.step(hover_currents)
    for sample, copy in zip(samples, kept, strict=True):
        np.testing.assert_array_equal(sample.distance, copy)
        assert not sample.distance.flags.writeable and not sample.status.flags.writeable


def test_the_kernel_cache_key_follows_the_plant_and_sensor_sources() -> None:
    kernel = simulator._ADVANCE.py_func  # type: ignore[attr-defined]
    keys = [cell.cell_contents for cell in kernel.__closure__ or ()]
    assert simulator.source_digest(dynamics, sensing, lab) in keys
    assert simulator.source_digest(dynamics) != simulator.source_digest(dynamics, sensing)


def test_after_warm_up_stepping_compiles_nothing(stage: Stage, hover_currents: FloatArray) -> None:
    simulator.warm_up(stage)
    before = len(simulator._ADVANCE.signatures)  # type: ignore[attr-defined]
    sim = _simulator(stage, hover_currents, EVERYTHING)
    sim.step(list(hover_currents))
    sim.run(np.tile(hover_currents, (3, 1)))
    sim.step(hover_currents[::-1].astype(np.float32))
    read_only = sim.run(np.tile(hover_currents, (2, 1))).applied_currents
    sim.step(read_only[0])
    sim.run(read_only)
    assert len(simulator._ADVANCE.signatures) == before >= 1  # type: ignore[attr-defined]
