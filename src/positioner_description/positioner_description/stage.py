"""The stage description: one source of truth for the positioner's physical data.

The frozen, validated dataclasses of the stage (``data/stage.yaml`` is loaded into them by
:func:`positioner_description.stage_loader.load_stage`). Everything the paper gives is
taken from it; what it leaves out is chosen in the YAML and explained in ``docs/stage.md``.
Derived quantities (e.g. the cylindrical coils' current gain from the 55 mA hover, the fluid
level from the 95 % offload) are computed here, never stored twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_description.errors import ConfigError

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
