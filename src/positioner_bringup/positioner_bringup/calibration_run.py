"""The calibration check's excitation and its run on the simulated stage (lockstep, no ROS).

The platen hovers at the operating pose under the controller (the pose estimator and the
controller cores the nodes run); after ``settle_s`` the known excitation of
:mod:`positioner_control.control.excitation` (the one the controller node adds on the live
graph, ``~/start_excitation``) is added to the controller's coil command for ``duration_s``.

The record is the readings the estimator was given and the currents commanded (controller
plus excitation), sample by sample: what :func:`positioner_driver.calibration_check.
check_calibration` fits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from positioner_bringup.errors import BringupError
from positioner_control.control import SetpointSample, make_controller
from positioner_control.control.excitation import (
    NULL_CURRENTS,
    ExcitationConfig,
    excitation_currents,
)
from positioner_control.estimation import PoseEstimator
from positioner_control.estimation.solver import solve_pose
from positioner_description import Stage, sensor_jacobian, sensor_readings
from positioner_driver.calibration_check import (
    CheckConfig,
    CheckResult,
    LinearPlant,
    check_calibration,
)
from positioner_sim import SimConfig, Simulator, equilibrium_currents
from positioner_sim.plant import linearize

__all__ = ['NULL_CURRENTS', 'ExcitationConfig', 'excitation_currents']

FloatArray = npt.NDArray[np.float64]
_STIFFNESS_STEP_A = 1e-2


def linear_plant(stage: Stage, pose: npt.ArrayLike | None = None) -> LinearPlant:
    """The plant model of the check at ``pose`` (default the operating pose), from the
    simulator's plant model, about the equilibrium currents there.

    The stiffness per coil ampere is the central difference of the plant's linearization at
    the equilibrium currents +- ``_STIFFNESS_STEP_A`` in that coil (the force is linear in the
    current, so the difference is exact up to rounding).
    """
    pose = np.array(stage.operating_pose if pose is None else pose, dtype=np.float64)
    currents = equilibrium_currents(stage, pose)
    base = linearize(stage, pose, currents)
    per_ampere = np.empty((8, 6, 6))
    for j in range(8):
        step = np.zeros(8)
        step[j] = _STIFFNESS_STEP_A
        high = linearize(stage, pose, currents + step).stiffness
        low = linearize(stage, pose, currents - step).stiffness
        per_ampere[j] = (high - low) / (2.0 * _STIFFNESS_STEP_A)
    return LinearPlant(
        mass_matrix=base.mass_matrix,
        damping=base.damping,
        stiffness=base.stiffness,
        stiffness_per_ampere=per_ampere,
        current_matrix=base.current_matrix,
        currents_a=currents,
        readings_m=sensor_readings(stage, pose),
        sensor_jacobian=sensor_jacobian(stage, pose),
    )


@dataclass(frozen=True)
class ExcitationRecord:
    """What a calibration run recorded, sample by sample from the excitation's start.

    ``distances_m`` (n, 6) the readings the estimator got, ``currents_a`` (n, 8) the currents
    commanded for the period after each reading, ``true_pose`` (n, 6) the simulator's pose
    (the simulated stage only), ``rate_hz`` the sample rate.
    """

    distances_m: FloatArray
    currents_a: FloatArray
    true_pose: FloatArray
    rate_hz: float

    @property
    def excursion(self) -> FloatArray:
        """Largest ``|true pose - operating pose|`` per axis during the excitation."""
        result: FloatArray = np.abs(self.true_pose - self.true_pose[0]).max(axis=0)
        return result


def run_excitation(
    stage: Stage,
    sim_config: SimConfig,
    excitation: ExcitationConfig,
    controller_kind: str = 'asmc',
) -> ExcitationRecord:
    """Hover, excite and record on the simulated stage (module docstring).

    ``sim_config`` should start levitated at the operating pose (see :func:`hover_sim_config`).

    Raises
    ------
    BringupError
        The excitation with the controller's command would exceed the current limit, or the
        platen left the travel.
    """
    rate = sim_config.rate_hz
    limit = stage.coils.current_limit_a
    sim = Simulator(stage, sim_config)
    estimator = PoseEstimator(stage)
    controller = make_controller(controller_kind, stage, dt_s=1.0 / rate)
    hold = SetpointSample.at_rest(stage.operating_pose)
    added = excitation_currents(excitation, rate)
    settle = int(round(excitation.settle_s * rate))
    total = settle + len(added)
    distances, currents, truth = np.empty((total, 6)), np.empty((total, 8)), np.empty((total, 6))
    sample = sim.sample()
    for k in range(total):
        estimate = estimator.update(sample.distance, sample.status, sample.time_s)
        command = controller.step(estimate.pose, estimate.velocity, hold, estimate.valid).currents
        if k >= settle:
            command = command + added[k - settle]
        if np.max(np.abs(command)) > limit:
            raise BringupError(
                f'calibration excitation: coil current {np.max(np.abs(command)):.3f} A at '
                f't = {sample.time_s:.3f} s exceeds the limit {limit} A: lower the amplitude'
            )
        distances[k], currents[k], truth[k] = sample.distance, command, sim.true_pose
        sample = sim.step(command)
        if not stage.in_travel(sim.true_pose):
            raise BringupError(
                f'calibration excitation: the platen left the travel at t = {sim.time_s:.3f} s'
            )
    return ExcitationRecord(distances[settle:], currents[settle:], truth[settle:], rate)


def hover_sim_config(
    stage: Stage,
    seed: int = 0,
    gain_error: npt.ArrayLike = (0.0,) * 6,
    offset_error_m: npt.ArrayLike = (0.0,) * 6,
    plant_profile: str = 'lab',
    rate_hz: float = 1000.0,
) -> SimConfig:
    """A simulator levitated at the operating pose, with the given sensor calibration errors."""
    pose = np.array(stage.operating_pose)
    return SimConfig(
        rate_hz=rate_hz,
        seed=seed,
        initial_pose=tuple(pose),
        initial_currents=tuple(equilibrium_currents(stage, pose)),
        sensor_gain_error=tuple(float(v) for v in np.asarray(gain_error, dtype=float)),
        sensor_offset_error_m=tuple(float(v) for v in np.asarray(offset_error_m, dtype=float)),
        plant_profile=plant_profile,
    )


def input_delay_s(sim_config: SimConfig) -> float:
    """Delay of a commanded current to its force on the simulated stage [s]: the plant's
    actuation delay plus half a period (the zero-order hold's mean)."""
    return (sim_config.lab.actuation_delay_periods + 0.5) / sim_config.rate_hz


def is_finite_record(record: ExcitationRecord) -> bool:
    """True when every reading and current of the record is a finite number."""
    return bool(
        np.all(np.isfinite(record.distances_m)) and np.all(np.isfinite(record.currents_a))
    ) and math.isfinite(record.rate_hz)


def check_at_hover(
    stage: Stage,
    plant: LinearPlant,
    names: tuple[str, ...],
    distances_m: FloatArray,
    currents_a: FloatArray,
    config: CheckConfig,
) -> CheckResult:
    """The check, refitted about the pose the platen really hovered at when a sensor is off.

    A large error (a gain error about the sensor's zero shifts its hover reading by the gain
    error times 10 mm) makes the platen hover far from the operating pose, where ``plant``
    is linearised. The first fit names the sensor; its correction gives the true mean pose;
    the second fit uses the plant model about that pose. Offsets are reported at the
    operating distances, as by :func:`check_calibration`.
    """
    first = check_calibration(plant, names, distances_m, currents_a, config)
    if not first.suspects:
        return first
    k = names.index(first.suspects[0])
    found = first.sensors[k]
    gain = found.gain if found.gain_off else 1.0
    offset = (found.offset_m if found.offset_off else 0.0) - (gain - 1.0) * plant.readings_m[k]
    mean = np.asarray(distances_m, dtype=np.float64).mean(axis=0)
    mean[k] = (mean[k] - offset) / gain
    pose, _, _ = solve_pose(stage, mean)
    hover = linear_plant(stage, pose)
    second = check_calibration(hover, names, distances_m, currents_a, config)
    shift = plant.readings_m - hover.readings_m  # o0 = o0' + (g - 1) (d0 - d0')
    return replace(
        second,
        sensors=tuple(
            replace(s, offset_m=s.offset_m + (s.gain - 1.0) * float(shift[i]))
            for i, s in enumerate(second.sensors)
        ),
    )
