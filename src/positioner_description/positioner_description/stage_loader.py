"""Loading the stage description: ``stage.yaml`` -> a built, validated :class:`Stage`.

The YAML holds what the paper gives and what it leaves out (explained in ``docs/stage.md``);
derived quantities (the cylindrical coils' current gain from the hover current, the coil face
points from the operating pose and gaps) are computed here once. Every error names the file,
the key and the reason in one line.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from positioner_description.errors import ConfigError, config_message, yaml_reason
from positioner_description.stage import (
    ACTUATOR_KINDS,
    COIL_NAMES,
    SENSOR_COUNT,
    Actuator,
    Buoyancy,
    Coils,
    Damping,
    FloatArray,
    MotionLimits,
    Sensor,
    Stage,
    _frozen_array,
    _number,
    _positive,
    _unit_vector,
)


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
