"""The stage description: one source of truth for the positioner's physical data.

Loads ``data/stage.yaml`` into frozen, validated dataclasses. Everything the paper gives is
taken from it; what it leaves out is chosen in the YAML and explained in ``docs/stage.md``.
Derived quantities (e.g. the cylindrical coils' current gain from the 55 mA hover, the fluid
level from the 95 % offload) are computed here, never stored twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from positioner_description.errors import ConfigError, config_message, yaml_reason

FloatArray = npt.NDArray[np.float64]

COIL_NAMES = ('x1', 'x2', 'y1', 'y2', 'z1', 'z2', 'z3', 'z4')
"""Coil order everywhere (paper eq. 6)."""
AXIS_NAMES = ('x', 'y', 'z', 'psi', 'phi', 'theta')
"""Pose / wrench order everywhere; psi, phi, theta rotate about x, y, z."""
SENSOR_COUNT = 6
ACTUATOR_KINDS = ('rectangular', 'cylindrical')


def _frozen_array(values: Any, shape: tuple[int, ...], what: str) -> FloatArray:
    try:
        array = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ConfigError(f'{what}: expected numbers of shape {shape}, got {values!r}') from error
    if array.shape != shape:
        raise ConfigError(f'{what}: expected shape {shape}, got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ConfigError(f'{what}: values must be finite, got {values!r}')
    array.setflags(write=False)
    return array


def _unit_vector(values: Any, what: str) -> FloatArray:
    vector = _frozen_array(values, (3,), what)
    norm = float(np.linalg.norm(vector))
    if not math.isclose(norm, 1.0, rel_tol=1e-9):
        raise ConfigError(f'{what}: must be a unit vector, has norm {norm}')
    return vector


def _number(value: Any, what: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError) as error:
        raise ConfigError(f'{what}: expected a number, got {value!r}') from error


def _positive(value: Any, what: str) -> float:
    number = _number(value, what)
    if not (math.isfinite(number) and number > 0.0):
        raise ConfigError(f'{what}: must be positive and finite, got {value!r}')
    return number


@dataclass(frozen=True)
class Actuator:
    """One electromagnetic actuator (magnet on the platen, coil on the stator), eq. 5.

    Force ``f = k_u(g) * u`` along ``force_dir`` (stator frame), applied at the magnet, with
    ``k_u(g) = k_u0 * exp(-(g - g0) / gap_decay_length_m)`` and air gap
    ``g = (magnet_world - coil_face_point_m) . coil_face_normal``.
    """

    name: str
    kind: str
    magnet_body_m: FloatArray
    force_dir: FloatArray
    coil_face_normal: FloatArray
    coil_face_point_m: FloatArray
    k_u0_n_a: float
    gap_decay_length_m: float


@dataclass(frozen=True)
class Sensor:
    """One optical displacement sensor: a beam from a stator mount to a target on the platen."""

    name: str
    mount_m: FloatArray
    beam_dir: FloatArray
    target_point_body_m: FloatArray
    target_normal_body: FloatArray


@dataclass(frozen=True)
class ActuatorArrays:
    """The eight actuators' fields stacked row-wise in coil order."""

    magnet_body_m: FloatArray
    force_dir: FloatArray
    coil_face_normal: FloatArray
    coil_face_point_m: FloatArray
    k_u0_n_a: FloatArray
    gap_decay_length_m: FloatArray


@dataclass(frozen=True)
class SensorArrays:
    """The six sensors' fields stacked row-wise in sensor order."""

    mount_m: FloatArray
    beam_dir: FloatArray
    target_point_body_m: FloatArray
    target_normal_body: FloatArray


@dataclass(frozen=True)
class Buoyancy:
    """Four cylinders hanging below the platen, immersed in fluid (paper sec. 2)."""

    offload_fraction: float
    fluid_density_kg_m3: float
    cylinder_radius_m: float
    cylinder_positions_m: FloatArray
    cylinder_length_m: float

    @property
    def cylinder_area_m2(self) -> float:
        """Cross-section of one cylinder [m^2]."""
        return math.pi * self.cylinder_radius_m**2


@dataclass(frozen=True)
class Damping:
    """Fluid damping: linear (eq. 3, 7), quadratic (eq. 1-2) and the coupling depth (eq. 7)."""

    linear_per_cylinder_n_s_m: FloatArray
    rotational_n_m_s_rad: FloatArray
    quadratic_per_cylinder_n_s2_m2: FloatArray
    couple_depth_m: float


@dataclass(frozen=True)
class Coils:
    """Electrical data and limits shared by the eight coils."""

    resistance_ohm: float
    inductance_h: float
    amplifier_bandwidth_hz: float
    current_limit_a: float
    slew_limit_a_s: float
    total_power_limit_w: float


@dataclass(frozen=True)
class MotionLimits:
    """Limits every setpoint trajectory must respect, per axis in pose order (checked before
    moving). Chosen well inside the actuators' force capacity, see ``data/stage.yaml``."""

    max_velocity: FloatArray
    """|velocity| limit (x, y, z [m/s], psi, phi, theta [rad/s])."""
    max_acceleration: FloatArray
    """|acceleration| limit (x, y, z [m/s^2], psi, phi, theta [rad/s^2])."""


@dataclass(frozen=True)
class Stage:
    """The whole stage description. Build it with :func:`load_stage`."""

    gravity_m_s2: float
    mass_kg: float
    inertia_kg_m2: FloatArray
    platen_size_m: FloatArray
    travel_lower: FloatArray
    travel_upper: FloatArray
    operating_pose: FloatArray
    air_gap_m: float
    vertical_hover_current_a: float
    buoyancy: Buoyancy
    damping: Damping
    coils: Coils
    actuators: tuple[Actuator, ...]
    sensors: tuple[Sensor, ...]
    sensor_noise_rms_m: float
    sensor_resolution_m: float
    sensor_range_m: FloatArray
    motion_limits: MotionLimits
    source: str = field(default='', compare=False)

    @property
    def weight_n(self) -> float:
        """Weight of the platen M g [N]."""
        return self.mass_kg * self.gravity_m_s2

    @property
    def mass_matrix(self) -> FloatArray:
        """M-bar = diag(M, M, M, Ixx, Iyy, Izz) of eq. 10 [kg, kg m^2]."""
        return np.diag(np.concatenate([np.full(3, self.mass_kg), self.inertia_kg_m2]))

    @property
    def hydrostatic_stiffness_n_m(self) -> float:
        """Loss of buoyancy per metre of rise, rho g A_total [N/m]."""
        area = self.buoyancy.cylinder_area_m2 * len(self.buoyancy.cylinder_positions_m)
        return self.buoyancy.fluid_density_kg_m3 * self.gravity_m_s2 * area

    @property
    def operating_immersion_m(self) -> float:
        """Immersed length of each cylinder at the operating point [m] (95 % offload there)."""
        volume = (
            self.buoyancy.offload_fraction
            * self.weight_n
            / (self.buoyancy.fluid_density_kg_m3 * self.gravity_m_s2)
        )
        count = len(self.buoyancy.cylinder_positions_m)
        return volume / (count * self.buoyancy.cylinder_area_m2)

    @property
    def cylinder_top_body_z_m(self) -> float:
        """Body-frame z where the cylinders join the platen's underside [m]."""
        return -0.5 * float(self.platen_size_m[2])

    @property
    def fluid_surface_z_m(self) -> float:
        """Stator-frame height of the fluid surface [m]."""
        bottom = (
            float(self.operating_pose[2])
            + self.cylinder_top_body_z_m
            - self.buoyancy.cylinder_length_m
        )
        return bottom + self.operating_immersion_m

    @property
    def lever_arm_horizontal_m(self) -> float:
        """d_a of eq. 6: distance from the centre to the horizontal actuators' lines [m]."""
        return abs(float(self.actuators[0].magnet_body_m[1]))

    @property
    def lever_arm_vertical_m(self) -> float:
        """d_b of eq. 6: distance from the centre to the vertical actuators [m]."""
        return abs(float(self.actuators[4].magnet_body_m[0]))

    @cached_property
    def actuator_arrays(self) -> ActuatorArrays:
        """The actuators' data stacked into arrays (coil order), for vectorized kinematics."""

        def stack(name: str) -> FloatArray:
            return np.array([getattr(a, name) for a in self.actuators], dtype=np.float64)

        return ActuatorArrays(
            magnet_body_m=stack('magnet_body_m'),
            force_dir=stack('force_dir'),
            coil_face_normal=stack('coil_face_normal'),
            coil_face_point_m=stack('coil_face_point_m'),
            k_u0_n_a=stack('k_u0_n_a'),
            gap_decay_length_m=stack('gap_decay_length_m'),
        )

    @cached_property
    def sensor_arrays(self) -> SensorArrays:
        """The sensors' data stacked into arrays (sensor order), for the forward model."""

        def stack(name: str) -> FloatArray:
            return np.array([getattr(s, name) for s in self.sensors], dtype=np.float64)

        return SensorArrays(
            mount_m=stack('mount_m'),
            beam_dir=stack('beam_dir'),
            target_point_body_m=stack('target_point_body_m'),
            target_normal_body=stack('target_normal_body'),
        )

    def in_travel(self, pose: npt.ArrayLike) -> bool:
        """True when ``pose`` lies inside the travel envelope (bounds included)."""
        p = np.asarray(pose, dtype=np.float64)
        return bool(np.all(p >= self.travel_lower) and np.all(p <= self.travel_upper))


def _coil_face_point(
    magnet_body: FloatArray, normal: FloatArray, op_pose: FloatArray, gap: float
) -> FloatArray:
    from positioner_description.kinematics import rotation_matrix

    magnet_world = op_pose[:3] + rotation_matrix(op_pose[3:]) @ magnet_body
    point = magnet_world - gap * normal
    point.setflags(write=False)
    return point


def _hover_gain(raw: dict[str, Any], weight: float, count: int) -> float:
    offload = _number(raw['buoyancy']['offload_fraction'], 'buoyancy.offload_fraction')
    current = _positive(
        raw['operating_point']['vertical_hover_current_a'],
        'operating_point.vertical_hover_current_a',
    )
    return (1.0 - offload) * weight / (count * current)


def _build_actuators(
    raw: dict[str, Any], op_pose: FloatArray, gap: float, weight: float
) -> tuple[Actuator, ...]:
    section = raw['actuators']
    layout = section['layout']
    if [a.get('name') for a in layout] != list(COIL_NAMES):
        raise ConfigError(f'actuators.layout: names must be {COIL_NAMES} in that order')
    vertical = sum(1 for a in layout if a['kind'] == 'cylindrical')
    gains = {
        'rectangular': _positive(
            section['rectangular']['k_u0_n_a'], 'actuators.rectangular.k_u0_n_a'
        ),
        'cylindrical': _hover_gain(raw, weight, vertical),
    }
    actuators = []
    for entry in layout:
        name, kind = entry['name'], entry['kind']
        if kind not in ACTUATOR_KINDS:
            raise ConfigError(f'actuator {name}: kind must be one of {ACTUATOR_KINDS}')
        magnet = _frozen_array(entry['magnet_m'], (3,), f'actuator {name}.magnet_m')
        normal = _unit_vector(entry['coil_face_normal'], f'actuator {name}.coil_face_normal')
        actuators.append(
            Actuator(
                name=name,
                kind=kind,
                magnet_body_m=magnet,
                force_dir=_unit_vector(entry['force_dir'], f'actuator {name}.force_dir'),
                coil_face_normal=normal,
                coil_face_point_m=_coil_face_point(magnet, normal, op_pose, gap),
                k_u0_n_a=gains[kind],
                gap_decay_length_m=_positive(
                    section[kind]['gap_decay_length_m'], f'actuators.{kind}.gap_decay_length_m'
                ),
            )
        )
    return tuple(actuators)


def _build_sensors(raw: dict[str, Any]) -> tuple[Sensor, ...]:
    layout = raw['sensors']['layout']
    if len(layout) != SENSOR_COUNT:
        raise ConfigError(f'sensors.layout: expected {SENSOR_COUNT} sensors, got {len(layout)}')
    sensors = []
    for entry in layout:
        name = entry['name']
        sensors.append(
            Sensor(
                name=name,
                mount_m=_frozen_array(entry['mount_m'], (3,), f'sensor {name}.mount_m'),
                beam_dir=_unit_vector(entry['beam_dir'], f'sensor {name}.beam_dir'),
                target_point_body_m=_frozen_array(
                    entry['target_point_m'], (3,), f'sensor {name}.target_point_m'
                ),
                target_normal_body=_unit_vector(
                    entry['target_normal'], f'sensor {name}.target_normal'
                ),
            )
        )
    return tuple(sensors)


def _build_motion_limits(section: dict[str, Any]) -> MotionLimits:
    limits = {}
    for key in ('max_velocity', 'max_acceleration'):
        values = _frozen_array(section[key], (6,), f'motion_limits.{key}')
        if np.any(values <= 0.0):
            raise ConfigError(f'motion_limits.{key}: every limit must be positive, got {values}')
        limits[key] = values
    return MotionLimits(**limits)


def _build_stage(raw: dict[str, Any], source: str) -> Stage:
    platen, op, buoy, damp, coils = (
        raw['platen'],
        raw['operating_point'],
        raw['buoyancy'],
        raw['damping'],
        raw['coils'],
    )
    gravity = _positive(raw['gravity_m_s2'], 'gravity_m_s2')
    mass = _positive(platen['mass_kg'], 'platen.mass_kg')
    op_pose = _frozen_array(op['pose'], (6,), 'operating_point.pose')
    gap = _positive(op['air_gap_m'], 'operating_point.air_gap_m')
    sensors_raw = raw['sensors']
    return Stage(
        gravity_m_s2=gravity,
        mass_kg=mass,
        inertia_kg_m2=_frozen_array(platen['inertia_kg_m2'], (3,), 'platen.inertia_kg_m2'),
        platen_size_m=_frozen_array(platen['size_m'], (3,), 'platen.size_m'),
        travel_lower=_frozen_array(raw['travel']['lower'], (6,), 'travel.lower'),
        travel_upper=_frozen_array(raw['travel']['upper'], (6,), 'travel.upper'),
        operating_pose=op_pose,
        air_gap_m=gap,
        vertical_hover_current_a=_positive(
            op['vertical_hover_current_a'], 'operating_point.vertical_hover_current_a'
        ),
        buoyancy=Buoyancy(
            offload_fraction=_positive(buoy['offload_fraction'], 'buoyancy.offload_fraction'),
            fluid_density_kg_m3=_positive(
                buoy['fluid_density_kg_m3'], 'buoyancy.fluid_density_kg_m3'
            ),
            cylinder_radius_m=_positive(buoy['cylinder_radius_m'], 'buoyancy.cylinder_radius_m'),
            cylinder_positions_m=_frozen_array(
                buoy['cylinder_positions_m'], (4, 2), 'buoyancy.cylinder_positions_m'
            ),
            cylinder_length_m=_positive(buoy['cylinder_length_m'], 'buoyancy.cylinder_length_m'),
        ),
        damping=Damping(
            linear_per_cylinder_n_s_m=_frozen_array(
                damp['linear_per_cylinder_n_s_m'], (3,), 'damping.linear_per_cylinder_n_s_m'
            ),
            rotational_n_m_s_rad=_frozen_array(
                damp['rotational_n_m_s_rad'], (3,), 'damping.rotational_n_m_s_rad'
            ),
            quadratic_per_cylinder_n_s2_m2=_frozen_array(
                damp['quadratic_per_cylinder_n_s2_m2'],
                (3,),
                'damping.quadratic_per_cylinder_n_s2_m2',
            ),
            couple_depth_m=_positive(damp['couple_depth_m'], 'damping.couple_depth_m'),
        ),
        coils=Coils(
            **{
                key: _positive(coils[key], f'coils.{key}')
                for key in (
                    'resistance_ohm',
                    'inductance_h',
                    'amplifier_bandwidth_hz',
                    'current_limit_a',
                    'slew_limit_a_s',
                    'total_power_limit_w',
                )
            }
        ),
        actuators=_build_actuators(raw, op_pose, gap, mass * gravity),
        sensors=_build_sensors(raw),
        sensor_noise_rms_m=_number(sensors_raw['noise_rms_m'], 'sensors.noise_rms_m'),
        sensor_resolution_m=_number(sensors_raw['resolution_m'], 'sensors.resolution_m'),
        sensor_range_m=_frozen_array(sensors_raw['range_m'], (2,), 'sensors.range_m'),
        motion_limits=_build_motion_limits(raw['motion_limits']),
        source=source,
    )


def _validate(stage: Stage) -> None:
    from positioner_description.kinematics import (
        force_kinematics_matrix,
        paper_force_kinematics_matrix,
    )
    from positioner_description.sensors import sensor_readings

    if not 0.0 < stage.buoyancy.offload_fraction < 1.0:
        raise ConfigError('buoyancy.offload_fraction: must lie in (0, 1)')
    if np.any(stage.travel_lower >= stage.travel_upper):
        raise ConfigError('travel: every lower bound must be below its upper bound')
    if not stage.in_travel(stage.operating_pose):
        raise ConfigError('operating_point.pose: lies outside the travel')
    rest_margin = stage.hydrostatic_stiffness_n_m * (
        float(stage.operating_pose[2]) - float(stage.travel_lower[2])
    )
    if rest_margin >= (1.0 - stage.buoyancy.offload_fraction) * stage.weight_n:
        raise ConfigError('buoyancy: would float the unpowered platen off its rest at z = 0')
    if stage.operating_immersion_m >= stage.buoyancy.cylinder_length_m:
        raise ConfigError(
            'buoyancy.cylinder_length_m: cylinders too short for the immersion the offload '
            'requires'
        )
    expected = paper_force_kinematics_matrix(
        stage.lever_arm_horizontal_m, stage.lever_arm_vertical_m
    )
    if not np.allclose(force_kinematics_matrix(stage, stage.operating_pose), expected, atol=1e-12):
        raise ConfigError('actuators.layout: does not reproduce the force kinematics of eq. 6')
    low, high = stage.sensor_range_m
    for z in (float(stage.travel_lower[2]), float(stage.travel_upper[2])):
        pose = stage.operating_pose.copy()
        pose[2] = z
        readings = sensor_readings(stage, pose)
        if np.any(readings <= low) or np.any(readings >= high):
            raise ConfigError(f'sensors.range_m: readings {readings} leave the range at z = {z} m')
    _validate_motion_limits(stage)


def _validate_motion_limits(stage: Stage) -> None:
    """The acceleration limits must be reachable with every coil within its current limit."""
    from positioner_description.kinematics import (
        air_gaps,
        current_gains,
        force_kinematics_matrix,
        net_gravity_wrench,
    )

    pose = stage.operating_pose
    per_amp = np.abs(force_kinematics_matrix(stage, pose)) * current_gains(
        stage, air_gaps(stage, pose)
    )
    capacity = per_amp.sum(axis=1) * stage.coils.current_limit_a - net_gravity_wrench(stage)
    needed = np.diag(stage.mass_matrix) * stage.motion_limits.max_acceleration
    if np.any(needed > capacity):
        raise ConfigError(
            f'motion_limits.max_acceleration: needs wrench {needed}, more than the '
            f'coils can give within current_limit_a: {capacity}'
        )


def default_stage_path() -> Path:
    """Path of the stage description shipped with this package."""
    return Path(str(resources.files('positioner_description') / 'data' / 'stage.yaml'))


def load_stage(path: str | Path | None = None) -> Stage:
    """Load, build and validate a stage description.

    Parameters
    ----------
    path
        A stage YAML file; ``None`` loads the one shipped with the package.

    Raises
    ------
    ConfigError
        When the file is missing, malformed or physically inconsistent; the one-line message
        reads ``<file>: <key>: <reason>`` (no key when the whole file is concerned).
    """
    file = Path(path) if path is not None else default_stage_path()
    try:
        raw = yaml.safe_load(file.read_text(encoding='utf-8'))
    except OSError as error:
        reason = f'cannot read the stage description: {error.strerror or error}'
        raise ConfigError(config_message(file, '', reason)) from error
    except yaml.YAMLError as error:
        raise ConfigError(config_message(file, '', yaml_reason(error))) from error
    if not isinstance(raw, dict):
        reason = f'the stage description must be a mapping, got {type(raw).__name__}'
        raise ConfigError(config_message(file, '', reason))
    try:
        stage = _build_stage(raw, str(file))
        _validate(stage)
    except ConfigError as error:  # its message is '<key>: <reason>'
        raise ConfigError(config_message(file, '', error)) from error
    except KeyError as error:
        raise ConfigError(config_message(file, str(error.args[0]), 'key is missing')) from error
    except (TypeError, ValueError, AttributeError) as error:
        reason = f'malformed ({type(error).__name__}: {error})'
        raise ConfigError(config_message(file, '', reason)) from error
    return stage
