"""Frozen, validated configuration of the simulator: rate, noise, disturbances, faults, mismatch.

Every field is SI. Vectors are stored as tuples so the configs stay hashable and immutable;
they accept any array-like on construction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from positioner_sim.errors import ConfigError
from positioner_sim.schedule import PlantChange

SENSOR_KINDS = ('dropout', 'stuck', 'spikes')
PLANT_PROFILES = ('lab', 'ideal')
DEFAULT_PLANT_PROFILE = 'lab'
"""The plant profile a SimConfig takes when none is given (docs/stage.md, lab plant)."""
COIL_COUNT = 8
SENSOR_COUNT = 6
DEFAULT_STOP_STIFFNESS_N_M = 2.0e4
"""Per pad: the resting platen sags ~1.3 um into its stops; vertical mode ~440 rad/s."""
DEFAULT_STOP_DAMPING_N_S_M = 80.0
"""Per pad: about 0.9 of critical damping of the vertical mode on the stops."""


def _vector(values: Any, size: int, what: str) -> tuple[float, ...]:
    try:
        result = tuple(float(v) for v in values)
    except (TypeError, ValueError) as error:
        raise ConfigError(f'{what}: expected {size} numbers, got {values!r}') from error
    if len(result) != size or not all(math.isfinite(v) for v in result):
        raise ConfigError(f'{what}: expected {size} finite numbers, got {values!r}')
    return result


def _finite(value: float, what: str, low: float = -math.inf, high: float = math.inf) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and low <= value <= high):
        raise ConfigError(f'{what}: must be finite and within [{low}, {high}], got {value!r}')


def _window(start_s: float, end_s: float, what: str) -> None:
    _finite(start_s, f'{what}.start_s', 0.0)
    if not (isinstance(end_s, int | float) and end_s > start_s):
        raise ConfigError(f'{what}: end_s ({end_s}) must be after start_s ({start_s})')


@dataclass(frozen=True)
class WrenchDisturbance:
    """An external force/torque on the centre of mass, stator frame.

    ``kind='constant'`` acts from ``start_s`` on (``start_s = 0``: always); ``'step'`` is the
    same with a later ``start_s``; ``'sine'`` adds ``wrench * sin(2 pi f (t - start_s) + phase)``
    for ``t >= start_s``. ``wrench`` = (fx, fy, fz [N], tau_psi, tau_phi, tau_theta [N m]).
    """

    kind: str
    wrench: Sequence[float]
    start_s: float = 0.0
    frequency_hz: float = 0.0
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ('constant', 'step', 'sine'):
            raise ConfigError(
                f"disturbance.kind: must be 'constant', 'step' or 'sine', got {self.kind!r}"
            )
        object.__setattr__(self, 'wrench', _vector(self.wrench, 6, 'disturbance.wrench'))
        _finite(self.start_s, 'disturbance.start_s', 0.0)
        _finite(self.phase_rad, 'disturbance.phase_rad')
        if self.kind == 'sine':
            _finite(self.frequency_hz, 'disturbance.frequency_hz', 1e-9)
        elif self.frequency_hz != 0.0:
            raise ConfigError(f'disturbance.frequency_hz: must be 0 for a {self.kind} disturbance')


@dataclass(frozen=True)
class SensorFault:
    """A fault of one sensor (index 0..5) during ``[start_s, end_s)``.

    * ``dropout``: with probability ``probability`` per sample the reading is lost: distance
      NaN, status DROPOUT (never a NaN without that status).
    * ``stuck``: the reading freezes at its value at the onset, status still OK (the sensor
      cannot know -- a consumer must detect it from the fit residual).
    * ``spikes``: with probability ``probability`` per sample, ``+-amplitude_m`` (random sign)
      is added, status OK.
    """

    kind: str
    sensor: int
    start_s: float = 0.0
    end_s: float = math.inf
    probability: float = 1.0
    amplitude_m: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in SENSOR_KINDS:
            raise ConfigError(
                f'sensor fault.kind: must be one of {SENSOR_KINDS}, got {self.kind!r}'
            )
        if not (isinstance(self.sensor, int) and 0 <= self.sensor < SENSOR_COUNT):
            raise ConfigError(f'sensor fault.sensor: must be 0..5, got {self.sensor!r}')
        _window(self.start_s, self.end_s, f'{self.kind} fault')
        _finite(self.probability, f'{self.kind} fault.probability', 0.0, 1.0)
        _finite(self.amplitude_m, f'{self.kind} fault.amplitude_m', 0.0)
        if self.kind == 'spikes' and self.amplitude_m <= 0.0:
            raise ConfigError('spikes fault.amplitude_m: must be positive')


COIL_FAULT_KINDS = ('open', 'short')


@dataclass(frozen=True)
class CoilFault:
    """A failed coil (index 0..7, coil order) from ``start_s`` on.

    ``kind`` ``'open'``: an open circuit, the coil carries no current (a read-back shows 0).
    ``'short'``: a short across the winding; the amplifier's current flows as commanded (a
    read-back shows it) but the coil makes no force.
    """

    coil: int
    start_s: float = 0.0
    kind: str = 'open'

    def __post_init__(self) -> None:
        if not (isinstance(self.coil, int) and 0 <= self.coil < COIL_COUNT):
            raise ConfigError(f'coil fault.coil: must be 0..7, got {self.coil!r}')
        _finite(self.start_s, 'coil fault.start_s', 0.0)
        if self.kind not in COIL_FAULT_KINDS:
            raise ConfigError(
                f'coil fault.kind: must be one of {", ".join(COIL_FAULT_KINDS)}, got {self.kind!r}'
            )


@dataclass(frozen=True)
class Mismatch:
    """Plant parameters scaled against the description (the controller still believes it).

    ``mass_scale`` scales the mass and the inertia (same body), ``damping_scale`` every
    damping coefficient (linear, rotational, quadratic), ``k_u_scale`` every coil's current
    gain. The fluid level stays where the description puts it.
    """

    mass_scale: float = 1.0
    damping_scale: float = 1.0
    k_u_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ('mass_scale', 'damping_scale', 'k_u_scale'):
            _finite(getattr(self, name), f'mismatch.{name}', 0.05, 20.0)


@dataclass(frozen=True)
class PlantProfile:
    """The lab effects of a plant profile (docs/stage.md, "The lab plant", gives each reason).

    Parameters
    ----------
    actuation_delay_periods
        Sample -> actuation delay in sample periods: the command computed from sample k takes
        effect this long after ``t_k`` (the DAQ's read-compute-write); any non-negative real.
    floor_velocity_rms_m_s
        Floor vibration: RMS velocity in every one-third-octave band of ``floor_band_hz``
        (a VC criterion curve), each of x, y, z, entering as base acceleration [m/s].
    floor_band_hz
        Centre frequencies of the first and last one-third-octave band of the criterion [Hz].
    floor_coupling
        Fraction of the floor's acceleration the platen feels relative to the stator [1]: 1 for
        a platen coupled to the stator only by its actuators; a platen on a fluid that moves
        with the stator and carries most of its weight follows it closely (docs/stage.md).
    current_noise_rms_a
        White noise of each coil's amplifier, per sample period, on its current [A RMS].
    force_ripple_fraction
        Random force ripple of each coil, per sample period, as a fraction (RMS) of its force.
    k_u_drift_fraction, damping_drift_fraction
        Thermal drift: every coil's current gain k_u and the fluid's viscous damping (linear
        and rotational) change by this fraction, first order from t = 0 [1].
    drift_time_constant_s
        Time constant of the thermal drift [s].
    """

    actuation_delay_periods: float = 0.0
    floor_velocity_rms_m_s: float = 0.0
    floor_band_hz: tuple[float, float] = (1.0, 80.0)
    floor_coupling: float = 1.0
    current_noise_rms_a: float = 0.0
    force_ripple_fraction: float = 0.0
    k_u_drift_fraction: float = 0.0
    damping_drift_fraction: float = 0.0
    drift_time_constant_s: float = 600.0

    def __post_init__(self) -> None:
        _finite(self.actuation_delay_periods, 'actuation_delay_periods', 0.0, 100.0)
        _finite(self.floor_velocity_rms_m_s, 'floor_velocity_rms_m_s', 0.0, 1e-3)
        low, high = _vector(self.floor_band_hz, 2, 'floor_band_hz')
        if not 0.1 <= low <= high <= 1000.0:
            raise ConfigError(
                f'floor_band_hz: need 0.1 <= first <= last <= 1000 Hz, got {(low, high)}'
            )
        object.__setattr__(self, 'floor_band_hz', (low, high))
        _finite(self.floor_coupling, 'floor_coupling', 0.0, 2.0)
        _finite(self.current_noise_rms_a, 'current_noise_rms_a', 0.0, 0.1)
        _finite(self.force_ripple_fraction, 'force_ripple_fraction', 0.0, 0.2)
        _finite(self.k_u_drift_fraction, 'k_u_drift_fraction', -0.9, 1.0)
        _finite(self.damping_drift_fraction, 'damping_drift_fraction', -0.9, 10.0)
        _finite(self.drift_time_constant_s, 'drift_time_constant_s', 1e-3, 1e7)

    @property
    def is_ideal(self) -> bool:
        """True when no lab effect is on (the plant of the ``ideal`` profile)."""
        return (
            self.actuation_delay_periods == 0.0
            and self.floor_velocity_rms_m_s == 0.0
            and self.current_noise_rms_a == 0.0
            and self.force_ripple_fraction == 0.0
            and self.k_u_drift_fraction == 0.0
            and self.damping_drift_fraction == 0.0
        )


PROFILES: dict[str, PlantProfile] = {
    'ideal': PlantProfile(),
    'lab': PlantProfile(
        actuation_delay_periods=1.0,
        floor_velocity_rms_m_s=12.5e-6,
        floor_band_hz=(1.0, 80.0),
        floor_coupling=0.05,
        current_noise_rms_a=0.2e-3,
        force_ripple_fraction=0.005,
        k_u_drift_fraction=-0.002,
        damping_drift_fraction=-0.04,
        drift_time_constant_s=600.0,
    ),
}
"""The named plant profiles; the values and their reasons: docs/stage.md, "The lab plant"."""
PROFILE_OVERRIDES = (
    'actuation_delay_s',
    'floor_velocity_rms_m_s',
    'floor_coupling',
    'current_noise_rms_a',
    'force_ripple_fraction',
    'k_u_drift_fraction',
    'damping_drift_fraction',
    'drift_time_constant_s',
)
"""SimConfig fields that override one value of the profile (None: the profile's)."""


@dataclass(frozen=True)
class SimConfig:
    """Configuration of :class:`positioner_sim.Simulator`.

    Parameters
    ----------
    rate_hz
        Sample (= control) rate [Hz]; commands are held for one period.
    seed
        Seed of every random stream (noise, dropouts, spikes).
    noise_rms_m
        White Gaussian sensor noise [m RMS]; ``None`` takes the stage's, 0 disables.
    quantization_m
        Reading resolution [m]; ``None`` takes the stage's, 0 disables.
    latency_samples
        Sensor latency [samples]: sample k reports the pose of sample k - latency.
    initial_pose, initial_velocity
        Start state (pose order x y z psi phi theta) [m, rad], [m/s, rad/s]. Zero pose is the
        platen resting on its stops.
    initial_currents
        Actual coil currents at the start [A] (the amplifiers' state), e.g. the equilibrium
        currents when starting levitated.
    substeps
        RK4 sub-steps per period. 4 (h = 0.25 ms): the fastest oscillation, the tilt on the
        stops (~1000 rad/s), gives omega h = 0.25 and the stops' damping pole (~-4000 /s)
        lambda h = -1, well inside RK4's accuracy and stability regions.
    contact_substeps
        RK4 sub-steps of a period in which a stop pad makes or breaks contact.
    disturbances
        External wrenches.
    sensor_drift_m_s
        Thermal drift of each sensor's reading [m/s], from t = 0.
    sensor_gain_error, sensor_offset_error_m
        Calibration error of each sensor: it reads ``(1 + gain_error) d + offset_error`` for
        the distance ``d`` along its beam (fraction [1], > -0.5 and < 0.5; [m], within
        +-1 mm), before drift, noise and quantization.
    sensor_faults, coil_faults
        Faults, see :class:`SensorFault` and :class:`CoilFault`.
    mismatch
        Plant parameter mismatch.
    plant_changes
        Plant parameters changed during the run (a payload placed, k_u or the fluid's damping
        drifting), see :class:`positioner_sim.schedule.PlantChange`.
    stop_stiffness_n_m, stop_damping_n_s_m
        Per-pad contact stiffness [N/m] and damping [N s/m] of the end stops.
    plant_profile
        ``'lab'`` (delay, floor vibration, actuator noise, thermal drift) or ``'ideal'`` (none
        of them); see :data:`PROFILES` and :attr:`lab`.
    actuation_delay_s, floor_velocity_rms_m_s, floor_coupling, current_noise_rms_a,
    force_ripple_fraction, k_u_drift_fraction, damping_drift_fraction, drift_time_constant_s
        Overrides of single profile values (:class:`PlantProfile`; the delay in seconds);
        ``None`` keeps the profile's.
    """

    rate_hz: float = 1000.0
    seed: int = 0
    noise_rms_m: float | None = None
    quantization_m: float | None = None
    latency_samples: int = 0
    initial_pose: Sequence[float] = (0.0,) * 6
    initial_velocity: Sequence[float] = (0.0,) * 6
    initial_currents: Sequence[float] = (0.0,) * 8
    substeps: int = 4
    contact_substeps: int = 64
    disturbances: tuple[WrenchDisturbance, ...] = ()
    sensor_drift_m_s: Sequence[float] = (0.0,) * 6
    sensor_gain_error: Sequence[float] = (0.0,) * 6
    sensor_offset_error_m: Sequence[float] = (0.0,) * 6
    sensor_faults: tuple[SensorFault, ...] = ()
    coil_faults: tuple[CoilFault, ...] = ()
    mismatch: Mismatch = field(default_factory=Mismatch)
    plant_changes: tuple[PlantChange, ...] = ()
    stop_stiffness_n_m: float = DEFAULT_STOP_STIFFNESS_N_M
    stop_damping_n_s_m: float = DEFAULT_STOP_DAMPING_N_S_M
    plant_profile: str = DEFAULT_PLANT_PROFILE
    actuation_delay_s: float | None = None
    floor_velocity_rms_m_s: float | None = None
    floor_coupling: float | None = None
    current_noise_rms_a: float | None = None
    force_ripple_fraction: float | None = None
    k_u_drift_fraction: float | None = None
    damping_drift_fraction: float | None = None
    drift_time_constant_s: float | None = None

    def __post_init__(self) -> None:
        _finite(self.rate_hz, 'rate_hz', 1.0, 100_000.0)
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ConfigError(f'seed: must be a non-negative int, got {self.seed!r}')
        for name in ('noise_rms_m', 'quantization_m'):
            value = getattr(self, name)
            if value is not None:
                _finite(value, name, 0.0, 1e-3)
        if not (isinstance(self.latency_samples, int) and 0 <= self.latency_samples <= 1000):
            raise ConfigError(
                f'latency_samples: must be an int in 0..1000, got {self.latency_samples!r}'
            )
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 1024):
            raise ConfigError(f'substeps: must be an int in 1..1024, got {self.substeps!r}')
        if not (
            isinstance(self.contact_substeps, int)
            and self.substeps <= self.contact_substeps <= 1024
        ):
            raise ConfigError(
                'contact_substeps: must be an int in substeps..1024, got '
                f'{self.contact_substeps!r}'
            )
        for name in ('initial_pose', 'initial_velocity'):
            object.__setattr__(self, name, _vector(getattr(self, name), 6, name))
        object.__setattr__(
            self,
            'initial_currents',
            _vector(self.initial_currents, COIL_COUNT, 'initial_currents'),
        )
        object.__setattr__(
            self, 'sensor_drift_m_s', _vector(self.sensor_drift_m_s, 6, 'sensor_drift_m_s')
        )
        for name, limit in (('sensor_gain_error', 0.5), ('sensor_offset_error_m', 1e-3)):
            errors = _vector(getattr(self, name), SENSOR_COUNT, name)
            for k, value in enumerate(errors):
                _finite(value, f'{name}[{k}]', -limit, limit)
            object.__setattr__(self, name, errors)
        for name, kind in (
            ('disturbances', WrenchDisturbance),
            ('sensor_faults', SensorFault),
            ('coil_faults', CoilFault),
            ('plant_changes', PlantChange),
        ):
            items = tuple(getattr(self, name))
            if not all(isinstance(item, kind) for item in items):
                raise ConfigError(f'{name}: every item must be a {kind.__name__}')
            object.__setattr__(self, name, items)
        if not isinstance(self.mismatch, Mismatch):
            raise ConfigError('mismatch: must be a Mismatch')
        _finite(self.stop_stiffness_n_m, 'stop_stiffness_n_m', 1.0, 1e9)
        _finite(self.stop_damping_n_s_m, 'stop_damping_n_s_m', 0.0, 1e6)
        if self.plant_profile not in PROFILES:
            raise ConfigError(
                f'plant_profile: must be one of {PLANT_PROFILES}, got {self.plant_profile!r}'
            )
        if self.actuation_delay_s is not None:
            _finite(self.actuation_delay_s, 'actuation_delay_s', 0.0, 100.0 / self.rate_hz)
        _ = self.lab  # validates the other overrides

    @property
    def lab(self) -> PlantProfile:
        """The profile's lab effects with this config's overrides applied (validated)."""
        base = PROFILES[self.plant_profile]
        values: dict[str, Any] = {}
        for name in PROFILE_OVERRIDES:
            value = getattr(self, name)
            if value is None:
                continue
            if not isinstance(value, int | float):
                raise ConfigError(f'{name}: must be a number or None, got {value!r}')
            if name == 'actuation_delay_s':
                values['actuation_delay_periods'] = round(float(value) * self.rate_hz, 9)
            else:
                values[name] = float(value)
        return replace(base, **values) if values else base

    @property
    def period_s(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz
