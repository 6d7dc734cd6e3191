"""Actuator kinematics: air gaps, gain law (eq. 5), force kinematics (eq. 6), allocation (eq. 9).

Exact in the pose: lever arms and air gaps follow the platen's rotation, so the paper's
constant matrices are the values of these functions at the operating point.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_description.stage import AXIS_NAMES, FloatArray, Stage


def rotation_matrix(angles: npt.ArrayLike) -> FloatArray:
    """Body-to-stator rotation ``R = Rz(theta) @ Ry(phi) @ Rx(psi)``.

    Parameters
    ----------
    angles
        ``(psi, phi, theta)`` [rad], rotations about x, y and z.
    """
    psi, phi, theta = (float(a) for a in np.asarray(angles, dtype=np.float64))
    cx, sx = np.cos(psi), np.sin(psi)
    cy, sy = np.cos(phi), np.sin(phi)
    cz, sz = np.cos(theta), np.sin(theta)
    return np.array(
        [
            [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx],
        ]
    )


def magnet_positions(stage: Stage, pose: npt.ArrayLike) -> FloatArray:
    """Stator-frame positions of the eight magnets [m], shape (8, 3), coil order."""
    p = np.asarray(pose, dtype=np.float64)
    rot = rotation_matrix(p[3:])
    result: FloatArray = p[:3] + stage.actuator_arrays.magnet_body_m @ rot.T
    return result


def air_gaps(stage: Stage, pose: npt.ArrayLike) -> FloatArray:
    """Air gap of each actuator [m] (the vector D of eq. 10), coil order."""
    arrays = stage.actuator_arrays
    offsets = magnet_positions(stage, pose) - arrays.coil_face_point_m
    result: FloatArray = np.einsum('ij,ij->i', offsets, arrays.coil_face_normal)
    return result


def current_gains(stage: Stage, gaps: npt.ArrayLike) -> FloatArray:
    """Current gain ``k_u(g) = k_u0 exp(-(g - g0) / lambda)`` of each coil [N/A] (eq. 5)."""
    arrays = stage.actuator_arrays
    g = np.asarray(gaps, dtype=np.float64)
    result: FloatArray = arrays.k_u0_n_a * np.exp(
        -(g - stage.air_gap_m) / arrays.gap_decay_length_m
    )
    return result


def gain_gap_slopes(stage: Stage, gaps: npt.ArrayLike) -> FloatArray:
    """``dk_u/dg`` of each coil [N/(A m)]; times the bias current it is eq. 5's ``k_d``."""
    result: FloatArray = -current_gains(stage, gaps) / stage.actuator_arrays.gap_decay_length_m
    return result


def force_kinematics_matrix(stage: Stage, pose: npt.ArrayLike) -> FloatArray:
    """Map from the eight actuator forces to the wrench at the centre of mass, eq. 6.

    Column ``i`` is ``[n_i; r_i x n_i]`` with ``n_i`` the force direction and ``r_i`` the
    magnet's position relative to the centre of mass, both in the stator frame, so the wrench
    ``(fx, fy, fz, tau_psi, tau_phi, tau_theta)`` is exact at any pose. Shape (6, 8).
    """
    p = np.asarray(pose, dtype=np.float64)
    arms = magnet_positions(stage, p) - p[:3]
    directions = stage.actuator_arrays.force_dir
    return np.vstack([directions.T, np.cross(arms, directions).T])


def paper_force_kinematics_matrix(d_a: float, d_b: float) -> FloatArray:
    """The constant force kinematics of the paper, eq. 6, for lever arms ``d_a``, ``d_b``."""
    return np.array(
        [
            [1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -d_b, d_b],
            [0.0, 0.0, 0.0, 0.0, -d_b, d_b, 0.0, 0.0],
            [d_a, -d_a, d_a, -d_a, 0.0, 0.0, 0.0, 0.0],
        ]
    )


def allocation_matrix() -> FloatArray:
    """The distribution of eq. 9: coil currents ``u = P @ U`` from ``U = (u_x .. u_theta)``.

    Shape (8, 6). It is the minimum-norm (minimum coil power) right inverse of eq. 6's
    structure for equal gains.
    """
    return np.array(
        [
            [0.5, 0.0, 0.0, 0.0, 0.0, 0.25],
            [0.5, 0.0, 0.0, 0.0, 0.0, -0.25],
            [0.0, 0.5, 0.0, 0.0, 0.0, 0.25],
            [0.0, 0.5, 0.0, 0.0, 0.0, -0.25],
            [0.0, 0.0, 0.25, 0.0, -0.5, 0.0],
            [0.0, 0.0, 0.25, 0.0, 0.5, 0.0],
            [0.0, 0.0, 0.25, -0.5, 0.0, 0.0],
            [0.0, 0.0, 0.25, 0.5, 0.0, 0.0],
        ]
    )


def coil_wrench_matrix(stage: Stage) -> FloatArray:
    """``T diag(k_u)`` at the operating point: the wrench of unit coil currents, (6, 8) [N/A,
    N m/A] (eq. 5, 6)."""
    gains = current_gains(stage, air_gaps(stage, stage.operating_pose))
    result: FloatArray = force_kinematics_matrix(stage, stage.operating_pose) * gains
    return result


UNACTUATED_TOLERANCE = 1e-9
"""Singular value of the remaining coils' wrench map, relative to its largest, below which a
wrench direction counts as without actuation [1]."""


def unactuated_axes(wrench_of_currents: FloatArray, excluded: npt.ArrayLike) -> tuple[str, ...]:
    """The axes (names of ``AXIS_NAMES``) no combination of the coils not ``excluded`` moves.

    Empty while the remaining columns of eq. 6 still span every wrench (one coil of the
    horizontal and one of the vertical group may fail); otherwise the axes in the directions
    left without actuation, e.g. ``('y',)`` without y1 and y2.
    """
    live = ~np.asarray(excluded, dtype=np.bool_)
    columns = wrench_of_currents[:, live]
    left, singular, _ = np.linalg.svd(columns, full_matrices=True)
    top = float(singular[0]) if singular.size else 0.0
    rank = int(np.sum(singular > UNACTUATED_TOLERANCE * top)) if top > 0.0 else 0
    lost = np.max(np.abs(left[:, rank:]), axis=1) if rank < 6 else np.zeros(6)
    return tuple(AXIS_NAMES[i] for i in np.flatnonzero(lost > 1e-6))


def input_matrix(stage: Stage, pose: npt.ArrayLike | None = None) -> FloatArray:
    """``B_u`` of eq. 10: wrench per unit virtual control ``U`` at ``pose`` (default: operating).

    ``B_u = T(pose) @ diag(k_u(D(pose))) @ P``; diagonal at the operating point:
    ``diag(k_rec, k_rec, k_cyl, d_b k_cyl, d_b k_cyl, d_a k_rec)``.
    """
    p = stage.operating_pose if pose is None else np.asarray(pose, dtype=np.float64)
    gains = current_gains(stage, air_gaps(stage, p))
    result: FloatArray = force_kinematics_matrix(stage, p) @ np.diag(gains) @ allocation_matrix()
    return result


def coil_power(stage: Stage, currents: npt.ArrayLike) -> float:
    """Total ohmic power of the coils ``sum(i^2) R`` [W]."""
    i = np.asarray(currents, dtype=np.float64)
    return float(np.dot(i, i) * stage.coils.resistance_ohm)


def net_gravity_wrench(stage: Stage) -> FloatArray:
    """``G`` of eq. 10-12: the weight the buoyancy leaves at the operating point [N, N m].

    ``G = (0, 0, (1 - offload) M g, 0, 0, 0)``; the bias currents ``B_u^-1 G`` (eq. 12) carry it.
    """
    result = np.zeros(6)
    result[2] = (1.0 - stage.buoyancy.offload_fraction) * stage.weight_n
    return result
