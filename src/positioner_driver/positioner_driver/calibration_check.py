"""Sensor calibration check: each sensor's gain and offset fitted against the platen's dynamics.

Six sensors for six degrees of freedom leave no redundancy: any calibration error of one
sensor is solved into a pose that fits the readings exactly, so no sensor-derived figure shows
it. The dynamics do: with the platen hovering under control and a known excitation superposed
on the controller's command, the motion the sensors report must obey the plant model driven
by the applied coil currents (paper eq. 10 in plant terms, about the operating point)::

    M xdd = A xd + K(i) x + B (i - i0),    K(i) = K0 + sum_j (i_j - i0_j) K_j

``x`` the pose deviation from the operating pose, ``i`` the eight coil currents (the
controller's command and the excitation together: both are known inputs), ``K_j`` the change
of stiffness per ampere of coil j (the air-gap slope of the current gain, eq. 5-6: currents
that make no wrench still make x and y stiff, so that offsets there show).

Each sensor reads ``d_m = g d + o`` for the true distance ``d``; the pose the fit uses is the
linear solution ``x = J^-1 (d - d0)`` of the corrected readings ``d = d0 + (d_m - d0) / g -
o0 / g`` with ``o0 = o + (g - 1) d0`` the reading error at the operating distance ``d0``
(the offset this module reports: it is the error that displaces the hovering platen). The
equation is linear in ``(1 / g, o0 / g)``; both sides pass the same fourth-order low-pass (a
state-variable filter: ``s^2 H``, ``s H``, ``H``) so that no raw derivative of the noisy
readings is taken.

One sensor at a time: for each sensor the least-squares fit of its two unknowns, the other
five as calibrated, and the share of the healthy model's residual it leaves. All twelve at
once cannot be told apart: no force depends on the yaw at the operating point while the coils
make no wrench, so opposite offsets of s4 and s5 (a yaw) are nearly invisible and a joint fit
turns the model's small errors into large errors there. A single sensor's offset moves the
pose along its own column of ``J^-1`` (for s4 or s5: x and yaw together), and the x part
pins it. The suspect is the sensor whose fit leaves the least residual, if its gain or offset
lies beyond the tolerances by ``sigma_factor`` standard deviations. The standard deviations
come from a delete-one-block jackknife (the residuals are coloured by the filter and the
controller, so the textbook covariance would be too small). With errors on several sensors
the check names the largest; correct it and run the check again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
from scipy import signal

from positioner_driver.errors import CalibrationCheckError, ConfigError

FloatArray = npt.NDArray[np.float64]
SENSOR_COUNT = 6
COIL_COUNT = 8


def _positive(value: float, name: str, high: float = math.inf) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and 0.0 < value <= high):
        raise ConfigError(f'{name}: must be a finite number in (0, {high}], got {value!r}')


@dataclass(frozen=True)
class LinearPlant:
    """The plant model of the fit, about an equilibrium (see the module docstring).

    Attributes
    ----------
    mass_matrix, damping, stiffness
        M (6, 6) [kg, kg m^2], A (6, 6) [N s/m ...], K0 (6, 6) [N/m ...] at ``currents_a``.
    stiffness_per_ampere
        K_j (8, 6, 6): d K / d i_j [N/(m A) ...].
    current_matrix
        B (6, 8): wrench per coil ampere [N/A, N m/A].
    currents_a
        i0 (8,): the equilibrium currents [A].
    readings_m
        d0 (6,): the sensor readings at the operating pose [m].
    sensor_jacobian
        J (6, 6): d readings / d pose at the operating pose [m/m, m/rad].
    """

    mass_matrix: FloatArray
    damping: FloatArray
    stiffness: FloatArray
    stiffness_per_ampere: FloatArray
    current_matrix: FloatArray
    currents_a: FloatArray
    readings_m: FloatArray
    sensor_jacobian: FloatArray

    def __post_init__(self) -> None:
        shapes = {
            'mass_matrix': (6, 6),
            'damping': (6, 6),
            'stiffness': (6, 6),
            'stiffness_per_ampere': (COIL_COUNT, 6, 6),
            'current_matrix': (6, COIL_COUNT),
            'currents_a': (COIL_COUNT,),
            'readings_m': (SENSOR_COUNT,),
            'sensor_jacobian': (SENSOR_COUNT, 6),
        }
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ConfigError(
                    f'linear plant {name}: expected finite {shape}, got {value.shape}'
                )
            object.__setattr__(self, name, value)
        if abs(np.linalg.det(self.sensor_jacobian)) < 1e-12:
            raise ConfigError('linear plant sensor_jacobian: singular')


@dataclass(frozen=True)
class CheckConfig:
    """Settings of the fit and of the verdict.

    Parameters
    ----------
    rate_hz
        Sample rate of the record [Hz].
    filter_hz
        Corner of the fourth-order state-variable low-pass [Hz].
    input_delay_s
        Delay of the recorded currents to the force they make [s] (the actuation delay plus
        half a period of the zero-order hold).
    discard_s
        Start of the record left out of the fit (the filters' transient) [s].
    blocks
        Blocks of the jackknife (the uncertainty).
    gain_tolerance
        A sensor is suspect when ``|gain - 1|`` exceeds this [1] ...
    offset_tolerance_m
        ... or ``|offset|`` exceeds this [m], by more than ``sigma_factor`` standard
        deviations in either case.
    sigma_factor
        Standard deviations an estimate must lie beyond the tolerance to name a sensor.
    """

    rate_hz: float = 1000.0
    filter_hz: float = 8.0
    input_delay_s: float = 0.0005
    discard_s: float = 0.5
    blocks: int = 10
    gain_tolerance: float = 0.01
    offset_tolerance_m: float = 5e-6
    sigma_factor: float = 3.0

    def __post_init__(self) -> None:
        _positive(self.rate_hz, 'rate_hz', 1e5)
        _positive(self.filter_hz, 'filter_hz', 0.25 * self.rate_hz)
        for name in ('input_delay_s', 'discard_s'):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 10.0):
                raise ConfigError(f'{name}: must be in [0, 10] s, got {value!r}')
        if not (isinstance(self.blocks, int) and 2 <= self.blocks <= 100):
            raise ConfigError(f'blocks: must be an int in 2..100, got {self.blocks!r}')
        _positive(self.gain_tolerance, 'gain_tolerance', 0.5)
        _positive(self.offset_tolerance_m, 'offset_tolerance_m', 1e-3)
        _positive(self.sigma_factor, 'sigma_factor', 100.0)


@dataclass(frozen=True)
class SensorEstimate:
    """One sensor's fit alone: it reads ``gain d + offset`` (offset at ``d0``).

    ``residual_left`` is the share of the healthy model's squared residual that the fit
    leaves [1]; ``gain_off`` / ``offset_off`` say that the gain / offset lies beyond its
    tolerance by ``sigma_factor`` standard deviations; ``suspect`` marks the sensor the check
    names.
    """

    name: str
    gain: float
    gain_sigma: float
    offset_m: float
    offset_sigma_m: float
    residual_left: float
    gain_off: bool = False
    offset_off: bool = False
    suspect: bool = False


@dataclass(frozen=True)
class CheckResult:
    """The fit of every sensor and the record's size (samples fitted)."""

    sensors: tuple[SensorEstimate, ...]
    samples: int

    @property
    def suspects(self) -> tuple[str, ...]:
        """Names of the sensors whose calibration is off (empty when all are healthy)."""
        return tuple(s.name for s in self.sensors if s.suspect)


def filter_bank(config: CheckConfig) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Discrete ``(b_0, b_1, b_2, a)`` of ``H = (w / (s + w))^4``, ``s H`` and ``s^2 H``.

    Tustin transforms of the three, with the common denominator ``a``; ``H`` has unit DC gain.
    """
    omega = 2.0 * math.pi * config.filter_hz
    denominator = np.poly(np.full(4, -omega))
    numerators = [np.array([omega**4]), np.array([omega**4, 0.0]), np.array([omega**4, 0, 0])]
    out = []
    a = np.zeros(1)
    for numerator in numerators:
        b, a = signal.bilinear(numerator, denominator, fs=config.rate_hz)
        out.append(np.asarray(b, dtype=np.float64))
    return out[0], out[1], out[2], np.asarray(a, dtype=np.float64)


def _delayed(currents: FloatArray, delay_samples: float) -> FloatArray:
    """``currents`` shifted later by a (fractional) number of samples, first row held."""
    n = len(currents)
    positions = np.clip(np.arange(n) - delay_samples, 0.0, n - 1.0)
    index = np.arange(n, dtype=np.float64)
    return np.stack([np.interp(positions, index, currents[:, j]) for j in range(COIL_COUNT)], 1)


def _regression(
    plant: LinearPlant,
    distances: FloatArray,
    currents: FloatArray,
    config: CheckConfig,
) -> tuple[FloatArray, FloatArray]:
    """The filtered equation as ``rows (n, 6, 12) @ theta = target (n, 6)``.

    ``theta = (1 / g, -o0 / g)`` per sensor (module docstring).
    """
    b0, b1, b2, a = filter_bank(config)
    inverse = np.linalg.inv(plant.sensor_jacobian)
    deviation = distances - plant.readings_m
    du = currents - plant.currents_a
    # stiffness at each sample K(i) (n, 6, 6)
    stiffness = plant.stiffness + np.einsum('nj,jab->nab', du, plant.stiffness_per_ampere)
    n = len(distances)
    rows = np.empty((n, 6, 2 * SENSOR_COUNT))
    for k in range(SENSOR_COUNT):
        pose = deviation[:, k, None] * inverse[None, :, k]  # (n, 6) pose of sensor k alone
        accel = signal.lfilter(b2, a, pose, axis=0)
        speed = signal.lfilter(b1, a, pose, axis=0)
        spring = signal.lfilter(b0, a, np.einsum('nab,nb->na', stiffness, pose), axis=0)
        rows[:, :, k] = accel @ plant.mass_matrix.T - speed @ plant.damping.T - spring
    for axis in range(6):  # a pose offset along each axis, then as sensor offsets
        rows[:, :, SENSOR_COUNT + axis] = -signal.lfilter(b0, a, stiffness[:, :, axis], axis=0)
    rows[:, :, SENSOR_COUNT:] = rows[:, :, SENSOR_COUNT:] @ inverse
    force = signal.lfilter(b0, a, du @ plant.current_matrix.T, axis=0)
    return rows, force


def check_calibration(
    plant: LinearPlant,
    names: tuple[str, ...],
    distances_m: npt.ArrayLike,
    currents_a: npt.ArrayLike,
    config: CheckConfig | None = None,
) -> CheckResult:
    """Fit every sensor's gain and offset to a record of an excitation (module docstring).

    Parameters
    ----------
    plant
        The plant model about the operating point.
    names
        The six sensors' names, in order.
    distances_m
        Readings (n, 6) [m] at the sample times, as the driver reports them.
    currents_a
        Coil currents (n, 8) [A] commanded at the same samples (controller plus excitation).
    config
        Fit and verdict settings.

    Raises
    ------
    CalibrationCheckError
        The record is too short, not finite or does not excite every sensor.
    """
    config = config or CheckConfig()
    distances = np.asarray(distances_m, dtype=np.float64)
    currents = np.asarray(currents_a, dtype=np.float64)
    if distances.ndim != 2 or distances.shape[1] != SENSOR_COUNT:
        raise CalibrationCheckError(f'readings: expected (n, 6), got {distances.shape}')
    if currents.shape != (len(distances), COIL_COUNT):
        raise CalibrationCheckError(
            f'currents: expected ({len(distances)}, 8) to match the readings, got {currents.shape}'
        )
    if len(names) != SENSOR_COUNT:
        raise CalibrationCheckError(f'names: expected 6 sensor names, got {len(names)}')
    if not (np.all(np.isfinite(distances)) and np.all(np.isfinite(currents))):
        raise CalibrationCheckError('the record has non-finite readings or currents')
    first = int(round(config.discard_s * config.rate_hz))
    if len(distances) - first < 20 * config.blocks:
        raise CalibrationCheckError(
            f'the record is too short: {len(distances)} samples, needs more than '
            f'{first + 20 * config.blocks} at {config.rate_hz:g} Hz'
        )
    applied = _delayed(currents, config.input_delay_s * config.rate_hz)
    rows, target = _regression(plant, distances, applied, config)
    rows, target = rows[first:], target[first:]
    scale = 1.0 / np.maximum(np.sqrt(np.mean(target**2, axis=0)), 1e-12)
    rows = rows * scale[None, :, None]
    nominal = np.concatenate([np.ones(SENSOR_COUNT), np.zeros(SENSOR_COUNT)])
    target = target * scale[None, :] - np.einsum('nai,i->na', rows, nominal)
    blocks = _block_normals(rows, target, config.blocks)
    estimates = [_single_sensor(k, name, blocks) for k, name in enumerate(names)]
    return CheckResult(_verdict(estimates, config), len(rows))


Normals = list[tuple[FloatArray, FloatArray, float]]


def _block_normals(rows: FloatArray, target: FloatArray, count: int) -> Normals:
    """``(R^T R, R^T y, y^T y)`` of ``count`` consecutive blocks of the record."""
    edges = np.linspace(0, len(rows), count + 1).astype(int)
    normals = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        r = rows[lo:hi].reshape(-1, rows.shape[2])
        y = target[lo:hi].reshape(-1)
        normals.append((r.T @ r, r.T @ y, float(y @ y)))
    return normals


def _single_sensor(k: int, name: str, blocks: Normals) -> SensorEstimate:
    """Sensor ``k`` fitted alone (its ``1 / g - 1`` and ``-o0 / g``), jackknife sigmas."""
    index = np.array([k, SENSOR_COUNT + k])
    parts = [(a[np.ix_(index, index)], b[index], c) for a, b, c in blocks]
    total_a = sum(p[0] for p in parts)
    total_b = sum(p[1] for p in parts)
    total_c = sum(p[2] for p in parts)
    if np.linalg.cond(total_a) > 1e12:
        raise CalibrationCheckError(
            f'sensor {name}: the record does not excite it (the fit is singular): record an '
            'excitation (positioner calibrate) rather than a plain hold'
        )
    delta = np.linalg.solve(total_a, total_b)
    left = (total_c - float(delta @ total_b)) / total_c if total_c > 0.0 else 1.0
    jack = np.array([np.linalg.solve(total_a - a, total_b - b) for a, b, _ in parts])
    gain, offset = 1.0 / (1.0 + delta[0]), -delta[1] / (1.0 + delta[0])
    gains, offsets = 1.0 / (1.0 + jack[:, 0]), -jack[:, 1] / (1.0 + jack[:, 0])
    count = len(parts)

    def spread(values: FloatArray) -> float:
        return math.sqrt((count - 1) / count * float(((values - values.mean()) ** 2).sum()))

    return SensorEstimate(
        name=name,
        gain=float(gain),
        gain_sigma=spread(gains),
        offset_m=float(offset),
        offset_sigma_m=spread(offsets),
        residual_left=float(left),
    )


def _verdict(estimates: list[SensorEstimate], config: CheckConfig) -> tuple[SensorEstimate, ...]:
    """Mark the suspect: of the sensors off beyond the tolerances, the best fit alone."""

    margin = config.sigma_factor
    marked = [
        replace(
            s,
            gain_off=bool(abs(s.gain - 1.0) > config.gain_tolerance + margin * s.gain_sigma),
            offset_off=bool(
                abs(s.offset_m) > config.offset_tolerance_m + margin * s.offset_sigma_m
            ),
        )
        for s in estimates
    ]
    candidates = [s for s in marked if s.gain_off or s.offset_off]
    if not candidates:
        return tuple(marked)
    worst = min(candidates, key=lambda s: s.residual_left)
    return tuple(replace(s, suspect=s is worst) for s in marked)
