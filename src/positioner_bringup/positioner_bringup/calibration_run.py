"""The calibration check's excitation and its run on the simulated stage (lockstep, no ROS).

The platen hovers at the operating pose under the controller (the pose estimator and the
controller cores the nodes run); after ``settle_s`` a known excitation is added to the
controller's coil command for ``duration_s``:

* on each of the six control axes (x, y, z, psi, phi, theta) a random telegraph of
  ``+-amplitude_a`` (eq. 9's control vector U, held ``pulse_s``, independent per axis), put
  on the coils through the allocation matrix (eq. 9);
* currents that make no wrench at the operating pose (the null space of eq. 9's coil map):
  ``null_current_a`` times ``(x1, x2, y1, y2) = (+, -, -, +)`` and ``(z1, z2, z3, z4) = (+,
  +, -, -)``, positive in the first half and negative in the second. They make a stiffness
  in x and y (and psi, phi: the gain's slope with the air gap, eq. 5), so that a pose offset
  changes the force and the fit sees it (z, psi and phi have the stiffness of the fluid and
  of the vertical bias currents already).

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
from positioner_control.estimation import PoseEstimator
from positioner_control.estimation.solver import solve_pose
from positioner_description import Stage, allocation_matrix, sensor_jacobian, sensor_readings
from positioner_driver.calibration_check import (
    CheckConfig,
    CheckResult,
    LinearPlant,
    check_calibration,
)
from positioner_sim import SimConfig, Simulator, equilibrium_currents
from positioner_sim.plant import linearize

FloatArray = npt.NDArray[np.float64]
NULL_CURRENTS = np.array([[1.0, -1.0, -1.0, 1.0, 0, 0, 0, 0], [0, 0, 0, 0, 1.0, 1.0, -1.0, -1.0]])
"""Coil current patterns (coil order, eq. 6) that make no wrench at the operating pose."""
_STIFFNESS_STEP_A = 1e-2


@dataclass(frozen=True)
class ExcitationConfig:
    """The excitation of the calibration check (module docstring).

    Parameters
    ----------
    duration_s
        Length of the excitation [s].
    settle_s
        Hover before it starts (the controller settles on the readings as they are) [s].
    amplitude_a
        Telegraph amplitude of each control axis, U of eq. 9 [A].
    pulse_s
        Hold time of each telegraph level [s].
    null_current_a
        Amplitude of the lateral and of the vertical wrench-free current pattern
        (:data:`NULL_CURRENTS`) [A].
    seed
        Seed of the telegraph.
    """

    duration_s: float = 8.0
    settle_s: float = 1.0
    amplitude_a: tuple[float, ...] = (0.05, 0.05, 0.03, 0.002, 0.002, 0.03)
    pulse_s: float = 0.05
    null_current_a: tuple[float, float] = (0.15, 0.0)
    seed: int = 0

    def __post_init__(self) -> None:
        for name, low, high in (
            ('duration_s', 0.5, 600.0),
            ('settle_s', 0.0, 60.0),
            ('pulse_s', 1e-3, 10.0),
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and low <= value <= high):
                raise BringupError(f'excitation {name}: must be in [{low}, {high}], got {value!r}')
        amplitude = tuple(float(a) for a in self.amplitude_a)
        if len(amplitude) != 6 or not all(0.0 <= a <= 0.2 for a in amplitude):
            raise BringupError(
                f'excitation amplitude_a: expected 6 numbers in [0, 0.2] A, got {self.amplitude_a}'
            )
        object.__setattr__(self, 'amplitude_a', amplitude)
        null = tuple(float(a) for a in self.null_current_a)
        if len(null) != 2 or not all(0.0 <= a <= 0.4 for a in null):
            raise BringupError(
                f'excitation null_current_a: expected 2 numbers in [0, 0.4] A, got '
                f'{self.null_current_a}'
            )
        object.__setattr__(self, 'null_current_a', null)
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise BringupError(f'excitation seed: must be a non-negative int, got {self.seed!r}')

    def peak_current_a(self) -> float:
        """Largest coil current the excitation adds to the controller's [A]."""
        peak = np.abs(allocation_matrix()) @ np.array(self.amplitude_a)
        return float((peak + np.array(self.null_current_a) @ np.abs(NULL_CURRENTS)).max())


def excitation_currents(config: ExcitationConfig, rate_hz: float) -> FloatArray:
    """The coil currents (n, 8) [A] the excitation adds, one row per sample of ``duration_s``."""
    n = int(round(config.duration_s * rate_hz))
    hold = max(1, int(round(config.pulse_s * rate_hz)))
    rng = np.random.default_rng(config.seed)
    levels = rng.choice((-1.0, 1.0), size=(n // hold + 1, 6))
    telegraph = np.repeat(levels, hold, axis=0)[: n + hold]
    # smooth steps (a Hann window of half a hold): far below the amplifiers' slew limit
    window = np.hanning(max(3, hold // 2 | 1))
    smooth = np.stack(
        [np.convolve(telegraph[:, a], window / window.sum(), mode='same') for a in range(6)], 1
    )
    control = smooth[:n] * np.array(config.amplitude_a)
    currents = control @ allocation_matrix().T
    sign = np.where(np.arange(n) < n // 2, 1.0, -1.0)
    currents += sign[:, None] * (np.array(config.null_current_a) @ NULL_CURRENTS)[None, :]
    result: FloatArray = currents
    return result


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
