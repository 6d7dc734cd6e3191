"""A quick rigid-body plant of eq. 7-10 for controller tests, and tests that it is sane.

The plant uses the exact gain law (eq. 5) and force kinematics (eq. 6) at the current pose,
linear + quadratic fluid damping (eq. 1-3, 7), buoyancy with its hydrostatic stiffness, and
gravity. The "estimator" adds white pose noise and differentiates with an alpha-beta filter.
It is a test helper; the real simulator lives in positioner_sim.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from positioner_control.control import damping_matrix, nominal_model
from positioner_description import (
    Stage,
    air_gaps,
    current_gains,
    force_kinematics_matrix,
    load_stage,
)

FloatArray = np.ndarray


@dataclass
class QuickPlant:
    """Semi-implicit Euler rigid body at ``dt_s`` with optional model mismatch.

    ``mass_scale`` scales mass, inertia and weight; the fluid still carries its offload
    fraction of the (scaled) weight, as after re-trimming the fluid level.
    """

    stage: Stage
    dt_s: float = 1e-3
    mass_scale: float = 1.0
    damping_scale: float = 1.0
    gain_scale: float = 1.0
    noise_m: float = 2e-6
    seed: int = 0
    pose: FloatArray = field(default_factory=lambda: np.zeros(6))
    velocity: FloatArray = field(default_factory=lambda: np.zeros(6))

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._inertia = np.diag(self.stage.mass_matrix) * self.mass_scale
        self._damping = damping_matrix(self.stage) * self.damping_scale
        self._quadratic = self.stage.damping.quadratic_per_cylinder_n_s2_m2 * 4.0
        self._cylinders = self.stage.buoyancy.cylinder_positions_m
        self._weight = self.stage.weight_n * self.mass_scale
        self._op_z = float(self.stage.operating_pose[2])
        self._estimate = self.pose.copy()
        self._rate = self.velocity.copy()
        lever = float(np.max(np.abs(self._cylinders)))
        self._noise = np.array([self.noise_m] * 3 + [self.noise_m / lever] * 3)

    def wrench(self, currents: FloatArray) -> FloatArray:
        """Total wrench on the platen at the present state [N, N m]."""
        gains = current_gains(self.stage, air_gaps(self.stage, self.pose)) * self.gain_scale
        magnetic = force_kinematics_matrix(self.stage, self.pose) @ (gains * currents)
        fluid = self._damping @ self.velocity
        fluid[:3] -= self._quadratic * self.velocity[:3] * np.abs(self.velocity[:3])
        return magnetic + fluid + self._buoyancy_wrench()

    def _buoyancy_wrench(self) -> FloatArray:
        stage = self.stage
        offload = stage.buoyancy.offload_fraction * self._weight
        k_cyl = stage.hydrostatic_stiffness_n_m / len(self._cylinders)
        x, y = self._cylinders[:, 0], self._cylinders[:, 1]
        rise = (self.pose[2] - self._op_z) + y * self.pose[3] - x * self.pose[4]
        forces = offload / len(self._cylinders) - k_cyl * rise
        result = np.zeros(6)
        result[2] = float(forces.sum()) - self._weight
        result[3] = float(y @ forces)
        result[4] = -float(x @ forces)
        return result

    def step(self, currents: FloatArray) -> None:
        """Advance one period with ``currents`` held."""
        accel = self.wrench(currents) / self._inertia
        self.velocity = self.velocity + self.dt_s * accel
        self.pose = self.pose + self.dt_s * self.velocity

    def measure(self) -> tuple[FloatArray, FloatArray]:
        """Noisy pose and its alpha-beta velocity estimate."""
        measured = self.pose + self._rng.normal(0.0, 1.0, 6) * self._noise
        predicted = self._estimate + self.dt_s * self._rate
        residual = measured - predicted
        self._estimate = predicted + 0.35 * residual
        self._rate = self._rate + (0.07 / self.dt_s) * residual
        return self._estimate.copy(), self._rate.copy()


@pytest.fixture(scope='module')
def stage() -> Stage:
    return load_stage()


def test_quick_plant_hovers_at_the_operating_point_with_the_bias_currents(stage: Stage) -> None:
    plant = QuickPlant(stage, pose=np.array(stage.operating_pose), noise_m=0.0)
    bias = nominal_model(stage).bias_currents
    for _ in range(200):
        plant.step(bias)
    assert np.max(np.abs(plant.pose - stage.operating_pose)) < 1e-9


@pytest.mark.parametrize('axis', [0, 1, 2])
def test_quick_plant_accelerates_along_a_positive_translation_command(
    stage: Stage, axis: int
) -> None:
    plant = QuickPlant(stage, pose=np.array(stage.operating_pose), noise_m=0.0)
    model = nominal_model(stage)
    control = np.zeros(6)
    control[axis] = 0.01
    from positioner_control.reference import allocate_currents

    plant.step(model.bias_currents + allocate_currents(control))
    expected = model.input_matrix[axis, axis] * 0.01 / stage.mass_kg
    assert plant.velocity[axis] == pytest.approx(expected * plant.dt_s, rel=1e-6)
