"""The stage description reproduces the paper's data and rejects inconsistent files."""

from pathlib import Path

import numpy as np
import pytest
import yaml

import positioner_description as desc
from positioner_description import ConfigError, load_stage


@pytest.fixture(scope='module')
def stage() -> desc.Stage:
    return load_stage()


def test_mass_properties_are_the_papers(stage: desc.Stage) -> None:
    assert stage.mass_kg == 0.407
    np.testing.assert_array_equal(stage.inertia_kg_m2, [4.635e-4, 4.551e-4, 9.176e-4])
    np.testing.assert_array_equal(
        np.diag(stage.mass_matrix), [0.407, 0.407, 0.407, 4.635e-4, 4.551e-4, 9.176e-4]
    )


def test_layout_reproduces_the_force_kinematics_of_eq_6(stage: desc.Stage) -> None:
    expected = desc.paper_force_kinematics_matrix(
        stage.lever_arm_horizontal_m, stage.lever_arm_vertical_m
    )
    actual = desc.force_kinematics_matrix(stage, stage.operating_pose)
    np.testing.assert_allclose(actual, expected, atol=1e-15)


def test_allocation_of_eq_9_is_the_minimum_norm_inverse_of_eq_6(stage: desc.Stage) -> None:
    d_a, d_b = stage.lever_arm_horizontal_m, stage.lever_arm_vertical_m
    kinematics = desc.paper_force_kinematics_matrix(d_a, d_b)
    scaled = kinematics @ desc.allocation_matrix()
    np.testing.assert_allclose(scaled, np.diag([1, 1, 1, d_b, d_b, d_a]), atol=1e-15)
    minimum_norm = np.linalg.pinv(kinematics) @ np.diag([1, 1, 1, d_b, d_b, d_a])
    np.testing.assert_allclose(desc.allocation_matrix(), minimum_norm, atol=1e-12)


def test_hover_at_two_millimetres_needs_55_milliamps_per_vertical_coil(stage: desc.Stage) -> None:
    net_weight = (1.0 - stage.buoyancy.offload_fraction) * stage.weight_n
    gains = desc.current_gains(stage, desc.air_gaps(stage, stage.operating_pose))
    hover = net_weight / gains[4:].sum()
    assert hover == pytest.approx(0.055, rel=1e-12)
    power = desc.coil_power(stage, [0, 0, 0, 0, hover, hover, hover, hover])
    assert power == pytest.approx(4 * 0.055**2 * 3.94, rel=1e-12)
    assert power == pytest.approx(0.0477, abs=5e-5)


def test_every_air_gap_is_five_millimetres_at_the_operating_point(stage: desc.Stage) -> None:
    np.testing.assert_allclose(desc.air_gaps(stage, stage.operating_pose), 5e-3, atol=1e-15)


@pytest.mark.parametrize(
    ('axis', 'delta', 'gap_change'),
    [
        (0, 1e-3, [-1e-3, 1e-3, 0, 0, 0, 0, 0, 0]),
        (1, 1e-3, [0, 0, -1e-3, 1e-3, 0, 0, 0, 0]),
        (2, 1e-3, [0, 0, 0, 0, 1e-3, 1e-3, 1e-3, 1e-3]),
    ],
)
def test_air_gaps_follow_translation(
    stage: desc.Stage, axis: int, delta: float, gap_change: list[float]
) -> None:
    pose = stage.operating_pose.copy()
    pose[axis] += delta
    change = desc.air_gaps(stage, pose) - desc.air_gaps(stage, stage.operating_pose)
    np.testing.assert_allclose(change, gap_change, atol=1e-15)


def test_input_matrix_is_diagonal_at_the_operating_point(stage: desc.Stage) -> None:
    b_u = desc.input_matrix(stage)
    np.testing.assert_allclose(b_u - np.diag(np.diag(b_u)), 0.0, atol=1e-15)
    k_rec, k_cyl = stage.actuators[0].k_u0_n_a, stage.actuators[4].k_u0_n_a
    d_a, d_b = stage.lever_arm_horizontal_m, stage.lever_arm_vertical_m
    np.testing.assert_allclose(
        np.diag(b_u), [k_rec, k_rec, k_cyl, d_b * k_cyl, d_b * k_cyl, d_a * k_rec]
    )


def test_rotation_matrix_is_orthonormal_and_composes_z_y_x() -> None:
    angles = np.array([3e-3, -4e-3, 5e-3])
    rot = desc.rotation_matrix(angles)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    rz = desc.rotation_matrix([0, 0, angles[2]])
    ry = desc.rotation_matrix([0, angles[1], 0])
    rx = desc.rotation_matrix([angles[0], 0, 0])
    np.testing.assert_allclose(rot, rz @ ry @ rx, atol=1e-15)


def test_sensor_readings_are_ten_millimetres_at_the_operating_point(stage: desc.Stage) -> None:
    np.testing.assert_allclose(
        desc.sensor_readings(stage, stage.operating_pose), 0.010, atol=1e-15
    )


def test_sensor_model_is_exact_under_rotation(stage: desc.Stage) -> None:
    """A vertical beam on a plane tilted by phi about y reads the plane's height at its x."""
    phi = 5e-3
    pose = np.array([0.0, 0.0, 2e-3, 0.0, phi, 0.0])
    reading = desc.sensor_readings(stage, pose)[0]
    sensor = stage.sensors[0]
    # the plane through the rotated target point with the rotated normal, hit at the beam's x, y
    rot = desc.rotation_matrix(pose[3:])
    point = pose[:3] + rot @ sensor.target_point_body_m
    normal = rot @ sensor.target_normal_body
    x, y = sensor.mount_m[:2]
    z_hit = point[2] - (normal[0] * (x - point[0]) + normal[1] * (y - point[1])) / normal[2]
    assert reading == pytest.approx(sensor.mount_m[2] - z_hit, abs=1e-15)


def test_sensor_jacobian_is_well_conditioned_over_the_travel(stage: desc.Stage) -> None:
    for corner in (stage.travel_lower, stage.travel_upper, stage.operating_pose):
        assert np.linalg.cond(desc.sensor_jacobian(stage, corner)) < 100.0


def _write_variant(tmp_path: Path, edit: object) -> Path:
    raw = yaml.safe_load(desc.default_stage_path().read_text())
    edit(raw)  # type: ignore[operator]
    path = tmp_path / 'stage.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize(
    ('edit', 'message'),
    [
        (lambda r: r['platen'].__setitem__('mass_kg', -1.0), 'platen.mass_kg'),
        (lambda r: r['platen'].__setitem__('inertia_kg_m2', [1.0, 2.0]), 'inertia'),
        (
            lambda r: r['actuators']['layout'][4].__setitem__('magnet_m', [0.06, 0.01, 0.0]),
            'eq. 6',
        ),
        (lambda r: r['actuators']['layout'].reverse(), 'names'),
        (lambda r: r['buoyancy'].__setitem__('cylinder_radius_m', 0.05), 'float'),
        (lambda r: r['sensors']['layout'].pop(), 'expected 6 sensors'),
        (lambda r: r['sensors']['layout'][0].__setitem__('beam_dir', [0, 0, -2]), 'unit vector'),
        (lambda r: r.pop('coils'), 'coils'),
    ],
)
def test_inconsistent_descriptions_are_rejected_with_a_reason(
    tmp_path: Path, edit: object, message: str
) -> None:
    with pytest.raises(ConfigError, match=message):
        load_stage(_write_variant(tmp_path, edit))


def test_a_missing_description_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match='cannot read'):
        load_stage(tmp_path / 'absent.yaml')
