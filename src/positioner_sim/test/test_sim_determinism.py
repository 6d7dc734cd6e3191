"""Determinism: seeds, batch == steps, compiled kernels == the same code interpreted, long batches.

Speed is measured by bench/bench_sim.py, not asserted here.
"""

from __future__ import annotations

import json

import numpy as np
import numpy.typing as npt
import pytest

import positioner_description
import positioner_sim
from positioner_description import Stage
from positioner_runtime.jit import HAVE_NUMBA, run_interpreted
from positioner_sim import BatchResult, CoilFault, SensorFault, SimConfig, Simulator

FloatArray = npt.NDArray[np.float64]

FAULTY = SimConfig(
    seed=11,
    latency_samples=2,
    sensor_drift_m_s=(1e-6, 0, 0, 0, 0, 0),
    sensor_faults=(
        SensorFault('dropout', 1, probability=0.2),
        SensorFault('spikes', 2, probability=0.1, amplitude_m=30e-6),
        SensorFault('stuck', 3, start_s=0.05),
    ),
    coil_faults=(CoilFault(6, start_s=0.08),),
)


def _commands(hover: FloatArray, steps: int) -> FloatArray:
    rng = np.random.default_rng(0)
    return 1.6 * hover + rng.normal(0.0, 2e-3, size=(steps, 8))


def _arrays(result: BatchResult) -> list[FloatArray]:
    return [
        result.time_s,
        result.distance,
        result.status.astype(float),
        result.true_pose,
        result.true_velocity,
        result.applied_currents,
    ]


def _same(a: BatchResult, b: BatchResult) -> None:
    for x, y in zip(_arrays(a), _arrays(b), strict=True):
        np.testing.assert_array_equal(x, y)


def test_the_same_seed_gives_the_same_run(stage: Stage, hover_currents: FloatArray) -> None:
    cmds = _commands(hover_currents, 300)
    _same(Simulator(stage, FAULTY).run(cmds), Simulator(stage, FAULTY).run(cmds))


def test_another_seed_gives_other_noise(stage: Stage, hover_currents: FloatArray) -> None:
    cmds = _commands(hover_currents, 50)
    # ideal: only the sensors draw noise (the lab plant's floor and coils move the platen too)
    a = Simulator(stage, SimConfig(seed=1, plant_profile='ideal')).run(cmds)
    b = Simulator(stage, SimConfig(seed=2, plant_profile='ideal')).run(cmds)
    np.testing.assert_array_equal(a.true_pose, b.true_pose)
    assert np.mean(a.distance != b.distance) > 0.5


def test_reset_replays_the_run(stage: Stage, hover_currents: FloatArray) -> None:
    sim = Simulator(stage, FAULTY)
    cmds = _commands(hover_currents, 200)
    first = sim.run(cmds)
    sim.reset()
    _same(first, sim.run(cmds))


def test_batch_equals_single_steps_bit_for_bit(stage: Stage, hover_currents: FloatArray) -> None:
    cmds = _commands(hover_currents, 200)
    batch = Simulator(stage, FAULTY).run(cmds)
    sim = Simulator(stage, FAULTY)
    samples = [sim.step(c) for c in cmds]
    np.testing.assert_array_equal(np.array([s.distance for s in samples]), batch.distance)
    np.testing.assert_array_equal(np.array([s.status for s in samples]), batch.status)
    assert [s.sample_index for s in samples] == list(range(1, 201))
    np.testing.assert_array_equal(sim.true_pose, batch.true_pose[-1])
    np.testing.assert_array_equal(sim.true_velocity, batch.true_velocity[-1])
    np.testing.assert_array_equal(sim.applied_currents, batch.applied_currents[-1])


_INTERPRETED = """
import json, sys
import numpy as np
from positioner_description import load_stage
from positioner_sim import SimConfig, Simulator, equilibrium_currents
from positioner_runtime.jit import HAVE_NUMBA
from numba.core import config
stage = load_stage()
hover = equilibrium_currents(stage)
cmds = 1.6 * hover + np.random.default_rng(0).normal(0.0, 2e-3, size=(40, 8))
sim = Simulator(stage, SimConfig(seed=3, contact_substeps=16))
r = sim.run(cmds)
json.dump({'disabled': bool(config.DISABLE_JIT), 'pose': r.true_pose.tolist(),
           'velocity': r.true_velocity.tolist(), 'distance': r.distance.tolist()}, sys.stdout)
"""


def test_compiled_kernels_agree_with_the_interpreted_python(
    stage: Stage, hover_currents: FloatArray
) -> None:
    assert HAVE_NUMBA, 'numba is required (ros2_ws/requirements-python.txt)'
    out = run_interpreted(_INTERPRETED, (positioner_sim, positioner_description))
    interpreted = json.loads(out)
    assert interpreted['disabled']
    cmds = 1.6 * hover_currents + np.random.default_rng(0).normal(0.0, 2e-3, size=(40, 8))
    compiled = Simulator(stage, SimConfig(seed=3, contact_substeps=16)).run(cmds)
    np.testing.assert_allclose(compiled.true_pose, interpreted['pose'], rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.true_velocity, interpreted['velocity'], rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.distance, interpreted['distance'], rtol=0, atol=1e-12)
    assert np.ptp(compiled.true_pose[:, 2]) > 1e-6  # the platen took off: contact exercised


def test_sixty_seconds_at_one_kilohertz_run_as_one_batch_and_hold_the_hover(
    stage: Stage, hover_currents: FloatArray
) -> None:
    """One batch of 60 000 samples: every one returned, finite, at the hover pose.

    Its speed (target: well under 2 s of wall time) is a benchmark row of bench/bench_sim.py
    (``batch 60 s at 1 kHz: wall time``), not a test: wall time depends on the machine's load.
    """
    config = SimConfig(  # the exact physics of the noise-free plant
        initial_pose=stage.operating_pose, initial_currents=hover_currents, plant_profile='ideal'
    )
    sim = Simulator(stage, config)
    result = sim.run(np.tile(hover_currents, (60_000, 1)))
    assert result.true_pose.shape == (60_000, 6)
    assert np.all(np.isfinite(result.true_pose)) and np.all(np.isfinite(result.distance))
    drift_m = np.max(np.abs(result.true_pose[:, 2] - stage.operating_pose[2]))
    assert drift_m < 0.1e-6, drift_m  # equilibrium currents, no controller


@pytest.mark.parametrize(
    'fields',
    [
        {'rate_hz': 0.0},
        {'seed': -1},
        {'noise_rms_m': -1e-6},
        {'latency_samples': -1},
        {'initial_pose': (0.0,) * 5},
        {'initial_currents': (np.nan,) * 8},
        {'substeps': 0},
        {'contact_substeps': 2},
        {'stop_stiffness_n_m': 0.0},
        {'disturbances': ('push',)},
    ],
)
def test_invalid_configs_are_rejected(fields: dict[str, object]) -> None:
    with pytest.raises(positioner_sim.ConfigError):
        SimConfig(**fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    'build',
    [
        lambda: positioner_sim.WrenchDisturbance('gust', (0,) * 6),
        lambda: positioner_sim.WrenchDisturbance('sine', (0,) * 6),
        lambda: positioner_sim.SensorFault('stuck', sensor=6),
        lambda: positioner_sim.SensorFault('spikes', sensor=0),
        lambda: positioner_sim.SensorFault('dropout', 0, start_s=1.0, end_s=0.5),
        lambda: positioner_sim.CoilFault(coil=8),
        lambda: positioner_sim.Mismatch(mass_scale=0.0),
    ],
)
def test_invalid_fault_and_disturbance_specs_are_rejected(build: object) -> None:
    with pytest.raises(positioner_sim.ConfigError):
        build()  # type: ignore[operator]


def test_bad_commands_are_rejected_and_excess_current_saturates(stage: Stage) -> None:
    sim = Simulator(stage, SimConfig())
    with pytest.raises(positioner_sim.SimError):
        sim.step(np.zeros(7))
    with pytest.raises(positioner_sim.SimError):
        sim.step(np.full(8, np.nan))
    sim.step(np.full(8, 10.0))
    assert sim.clipped_commands == 8
    assert np.all(sim.applied_currents <= stage.coils.current_limit_a)
