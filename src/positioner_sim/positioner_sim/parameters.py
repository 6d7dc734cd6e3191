"""The sim node's parameters as plain data, and their translation into a SimConfig (no rclpy).

Each parameter is declared once by the node from :data:`PARAMETERS` (name, default, unit-bearing
description, range or choices); :func:`config_from_parameters` turns the values into the
frozen :class:`positioner_sim.config.SimConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from positioner_runtime.affinity import AFFINITY_SPEC
from positioner_runtime.parameter_spec import ParameterSpec
from positioner_runtime.scheduling import (
    DDS_PRIORITY_SPEC,
    PRIORITY_PARAMETER,
    PRIORITY_SPEC,
)
from positioner_sim.config import (
    COIL_FAULT_KINDS,
    DEFAULT_PLANT_PROFILE,
    PLANT_PROFILES,
    CoilFault,
    Mismatch,
    SensorFault,
    SimConfig,
    WrenchDisturbance,
)
from positioner_sim.errors import ConfigError

CLOCK_MODES = ('realtime', 'lockstep')
PROFILE_DEFAULT = -1.0
"""Value of a plant-profile override parameter that keeps the profile's value."""
PROFILE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        'plant_profile',
        DEFAULT_PLANT_PROFILE,
        'lab: actuation delay, floor vibration, coil current noise and force ripple, thermal '
        'drift (docs/stage.md); ideal: none of them; the overrides below change single values',
        choices=PLANT_PROFILES,
    ),
    ParameterSpec(
        'actuation_delay_s',
        PROFILE_DEFAULT,
        'delay from a sample to the action of the command computed from it [s]; -1 = the '
        "profile's (lab: one period)",
        -1.0,
        0.1,
    ),
    ParameterSpec(
        'floor_velocity_rms_m_s',
        PROFILE_DEFAULT,
        'floor vibration: RMS velocity per one-third-octave band, 1-80 Hz, x y z [m/s]; -1 = '
        "the profile's",
        -1.0,
        1e-3,
    ),
    ParameterSpec(
        'floor_coupling',
        PROFILE_DEFAULT,
        "fraction of the floor's acceleration the platen feels relative to the stator (1 = no "
        "fluid) [1]; -1 = the profile's",
        -1.0,
        2.0,
    ),
    ParameterSpec(
        'current_noise_rms_a',
        PROFILE_DEFAULT,
        "coil current noise per sample period [A RMS]; -1 = the profile's",
        -1.0,
        0.1,
    ),
    ParameterSpec(
        'force_ripple_fraction',
        PROFILE_DEFAULT,
        "coil force ripple per sample period, RMS fraction of the force [1]; -1 = the profile's",
        -1.0,
        0.2,
    ),
    ParameterSpec(
        'k_u_drift_fraction',
        PROFILE_DEFAULT,
        'thermal drift of every coil gain k_u, first order, as a fraction (> -0.9) [1]; -1 = '
        "the profile's",
        -1.0,
        1.0,
    ),
    ParameterSpec(
        'damping_drift_fraction',
        PROFILE_DEFAULT,
        "thermal drift of the fluid's viscous damping, first order, as a fraction (> -0.9) [1]; "
        "-1 = the profile's",
        -1.0,
        10.0,
    ),
    ParameterSpec(
        'drift_time_constant_s',
        PROFILE_DEFAULT,
        "time constant of the thermal drift [s]; -1 = the profile's",
        -1.0,
        1e7,
    ),
)


PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('rate_hz', 1000.0, 'sample and control rate [Hz]', 1.0, 10_000.0),
    ParameterSpec(
        'clock_mode',
        'realtime',
        'realtime: drift-free wall-clock schedule; lockstep: publish /clock and '
        'advance when the command answering the last sample arrives',
        choices=CLOCK_MODES,
    ),
    ParameterSpec(
        'lockstep_timeout_s',
        1.0,
        'lockstep: hold the last command after waiting this long for an answer [s]',
        1e-3,
        60.0,
    ),
    ParameterSpec(
        'lockstep_wait_for_setpoint',
        True,
        'lockstep: before publishing the sample for time t, wait (up to lockstep_timeout_s) '
        'until a setpoint stamped >= t has been published, whenever a setpoint publisher '
        'exists, so every controller sees the setpoint for its sample (deterministic graphs)',
    ),
    ParameterSpec(
        'duration_s',
        0.0,
        'stop cleanly after this much simulated time; 0 = run forever [s]',
        0.0,
        1e7,
    ),
    ParameterSpec(
        'wait_for_peers_s',
        10.0,
        'wait this long for a sensors subscriber and a commands publisher (and the recorder, '
        'wait_for_recorder) before the first sample; 0 = start at once [s]',
        0.0,
        600.0,
    ),
    ParameterSpec(
        'wait_for_recorder',
        ('',),
        'topics the recorder must list on its latched /positioner/recorder/ready (its '
        'subscription matched every publisher there) before the first sample (up to '
        "wait_for_peers_s), so that its bag holds every sample; [''] = no wait",
    ),
    ParameterSpec(
        'executor', 'events', 'rclpy executor of the loop', choices=('events', 'single')
    ),
    PRIORITY_SPEC,
    AFFINITY_SPEC,
    DDS_PRIORITY_SPEC,
    ParameterSpec(
        'spin_wait',
        False,
        'realtime: busy-wait for each sample time instead of sleeping, so the loop thread '
        'takes a whole core but never waits for an idle CPU to wake up (docs/realtime.md); not '
        'together with realtime_priority',
    ),
    ParameterSpec('stage_path', '', "stage description YAML [path]; '' = the installed one"),
    ParameterSpec(
        'seed', 0, 'seed of all random streams (noise, dropouts, spikes) [1]', 0, 2**31 - 1
    ),
    ParameterSpec(
        'noise_rms_m', -1.0, 'sensor white noise [m RMS]; < 0 = the stage value', -1.0, 1e-3
    ),
    ParameterSpec(
        'quantization_m',
        -1.0,
        'sensor resolution [m]; < 0 = the stage value, 0 = none',
        -1.0,
        1e-3,
    ),
    ParameterSpec('latency_samples', 0, 'sensor latency [samples]', 0, 1000),
    ParameterSpec(
        'initial_pose',
        (0.0,) * 6,
        'start pose x y z [m], psi phi theta [rad]; zeros = resting on the stops',
    ),
    ParameterSpec(
        'initial_currents',
        (0.0,) * 8,
        'actual coil currents at the start, coil order x1 x2 y1 y2 z1 z2 z3 z4 [A]',
    ),
    ParameterSpec('mass_scale', 1.0, 'plant mismatch: mass and inertia scale [1]', 0.05, 20.0),
    ParameterSpec('damping_scale', 1.0, 'plant mismatch: damping scale [1]', 0.05, 20.0),
    ParameterSpec('k_u_scale', 1.0, 'plant mismatch: coil current gain scale [1]', 0.05, 20.0),
    ParameterSpec(
        'disturbance_kind',
        'none',
        'external wrench on the platen',
        choices=('none', 'constant', 'step', 'sine'),
    ),
    ParameterSpec(
        'disturbance_wrench',
        (0.0,) * 6,
        'disturbance fx fy fz [N], tau_psi tau_phi tau_theta [N m]',
    ),
    ParameterSpec('disturbance_start_s', 0.0, 'disturbance onset [s]', 0.0, 1e7),
    ParameterSpec('disturbance_frequency_hz', 1.0, 'sine disturbance frequency [Hz]', 1e-6, 1e4),
    ParameterSpec('sensor_drift_m_s', (0.0,) * 6, 'thermal drift of sensors s1..s6 [m/s]'),
    ParameterSpec(
        'sensor_gain_error',
        (0.0,) * 6,
        'calibration gain error of sensors s1..s6: reads (1 + e) d, each in (-0.5, 0.5) [1]',
    ),
    ParameterSpec(
        'sensor_offset_error_m',
        (0.0,) * 6,
        'calibration offset error of sensors s1..s6, each within +-1e-3 [m]',
    ),
    ParameterSpec(
        'sensor_fault_kind',
        'none',
        'fault of one sensor',
        choices=('none', 'dropout', 'stuck', 'spikes'),
    ),
    ParameterSpec('sensor_fault_index', 0, 'faulty sensor, 0..5 = s1..s6 [1]', 0, 5),
    ParameterSpec('sensor_fault_start_s', 0.0, 'sensor fault onset [s]', 0.0, 1e7),
    ParameterSpec('sensor_fault_end_s', 0.0, 'sensor fault end [s]; 0 = never ends', 0.0, 1e7),
    ParameterSpec(
        'sensor_fault_probability',
        1.0,
        'per-sample probability of a dropout / spike [1]',
        0.0,
        1.0,
    ),
    ParameterSpec('sensor_fault_amplitude_m', 50e-6, 'spike amplitude [m]', 0.0, 1e-2),
    ParameterSpec('coil_fault_index', -1, 'failed coil 0..7 (coil order); -1 = none [1]', -1, 7),
    ParameterSpec('coil_fault_start_s', 0.0, 'coil failure onset [s]', 0.0, 1e7),
    ParameterSpec(
        'coil_fault_kind',
        'open',
        "coil failure: 'open' (no current) | 'short' (current flows, no force)",
        choices=COIL_FAULT_KINDS,
    ),
    *PROFILE_PARAMETERS,
)


def _floats(value: Any, size: int, name: str) -> tuple[float, ...]:
    values = tuple(float(v) for v in value)
    if len(values) != size:
        raise ConfigError(f'{name}: expected {size} numbers, got {len(values)}')
    return values


def config_from_parameters(values: Mapping[str, Any]) -> SimConfig:
    """Build the SimConfig from the node's parameter values (missing ones take defaults)."""
    v: dict[str, Any] = {spec.name: spec.default for spec in PARAMETERS}
    v.update(values)
    if v['spin_wait'] and int(v[PRIORITY_PARAMETER]) > 0:
        raise ConfigError(
            f'spin_wait with {PRIORITY_PARAMETER} {v[PRIORITY_PARAMETER]}: a SCHED_FIFO thread '
            'that never sleeps starves everything else on its CPU; choose one'
        )
    disturbances: tuple[WrenchDisturbance, ...] = ()
    kind = str(v['disturbance_kind'])
    if kind != 'none':
        disturbances = (
            WrenchDisturbance(
                kind,
                _floats(v['disturbance_wrench'], 6, 'disturbance_wrench'),
                start_s=float(v['disturbance_start_s']),
                frequency_hz=float(v['disturbance_frequency_hz']) if kind == 'sine' else 0.0,
            ),
        )
    sensor_faults: tuple[SensorFault, ...] = ()
    fault = str(v['sensor_fault_kind'])
    if fault != 'none':
        end = float(v['sensor_fault_end_s'])
        sensor_faults = (
            SensorFault(
                fault,
                int(v['sensor_fault_index']),
                start_s=float(v['sensor_fault_start_s']),
                end_s=end if end > 0.0 else math.inf,
                probability=float(v['sensor_fault_probability']),
                amplitude_m=float(v['sensor_fault_amplitude_m']),
            ),
        )
    coil = int(v['coil_fault_index'])
    coil_faults = (
        (CoilFault(coil, float(v['coil_fault_start_s']), str(v['coil_fault_kind'])),)
        if coil >= 0
        else ()
    )
    noise, quant = float(v['noise_rms_m']), float(v['quantization_m'])
    overrides = {
        spec.name: float(v[spec.name])
        for spec in PROFILE_PARAMETERS[1:]
        if float(v[spec.name]) != PROFILE_DEFAULT
    }
    return SimConfig(
        plant_profile=str(v['plant_profile']),
        **overrides,  # type: ignore[arg-type]
        rate_hz=float(v['rate_hz']),
        seed=int(v['seed']),
        noise_rms_m=None if noise < 0.0 else noise,
        quantization_m=None if quant < 0.0 else quant,
        latency_samples=int(v['latency_samples']),
        initial_pose=_floats(v['initial_pose'], 6, 'initial_pose'),
        initial_currents=_floats(v['initial_currents'], 8, 'initial_currents'),
        disturbances=disturbances,
        sensor_drift_m_s=_floats(v['sensor_drift_m_s'], 6, 'sensor_drift_m_s'),
        sensor_gain_error=_floats(v['sensor_gain_error'], 6, 'sensor_gain_error'),
        sensor_offset_error_m=_floats(v['sensor_offset_error_m'], 6, 'sensor_offset_error_m'),
        sensor_faults=sensor_faults,
        coil_faults=coil_faults,
        mismatch=Mismatch(
            float(v['mass_scale']), float(v['damping_scale']), float(v['k_u_scale'])
        ),
    )
