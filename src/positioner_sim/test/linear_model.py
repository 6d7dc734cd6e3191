"""The plant's linear model (paper eq. 10) derived by hand from the stage description.

Independent of the simulator's kernels: the tests compare the simulator against it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import scipy.linalg

from positioner_description import (
    Stage,
    air_gaps,
    current_gains,
    force_kinematics_matrix,
)

FloatArray = npt.NDArray[np.float64]


def damping_matrix(stage: Stage) -> FloatArray:
    """``A`` of ``M xdd = A xd + ...``: drag of each cylinder at depth d, plus rotational."""
    bx, by, bz = stage.damping.linear_per_cylinder_n_s_m
    bpsi, bphi, btheta = stage.damping.rotational_n_m_s_rad
    d = stage.damping.couple_depth_m
    xs, ys = stage.buoyancy.cylinder_positions_m.T
    n = len(xs)
    a = np.zeros((6, 6))
    a[0, 0], a[1, 1], a[2, 2] = -n * bx, -n * by, -n * bz
    a[0, 4] = a[4, 0] = n * bx * d  # the paper's +4 b_x d_couple (phi row)
    a[1, 3] = a[3, 1] = -n * by * d  # physics: opposite sign to the paper's psi row
    a[3, 3] = -(bpsi + n * by * d**2 + bz * np.sum(ys**2))
    a[4, 4] = -(bphi + n * bx * d**2 + bz * np.sum(xs**2))
    a[5, 5] = -(btheta + bx * np.sum(ys**2) + by * np.sum(xs**2))
    return a


def hydrostatic_stiffness(stage: Stage) -> FloatArray:
    """``K`` of the buoyancy alone at the operating point (``M xdd = K x``)."""
    buoy = stage.buoyancy
    rho_g = buoy.fluid_density_kg_m3 * stage.gravity_m_s2
    area = buoy.cylinder_area_m2
    xs, ys = buoy.cylinder_positions_m.T
    own = len(xs) * math.pi * buoy.cylinder_radius_m**4 / 4.0  # each disc about its centre
    lift = buoy.offload_fraction * stage.weight_n
    bottom = stage.cylinder_top_body_z_m - buoy.cylinder_length_m
    depth_of_buoyancy_centre = -(bottom + 0.5 * stage.operating_immersion_m)
    k = np.zeros((6, 6))
    k[2, 2] = -stage.hydrostatic_stiffness_n_m
    k[3, 3] = -rho_g * (area * np.sum(ys**2) + own) + lift * depth_of_buoyancy_centre
    k[4, 4] = -rho_g * (area * np.sum(xs**2) + own) + lift * depth_of_buoyancy_centre
    return k


def actuator_wrench(stage: Stage, pose: FloatArray, currents: FloatArray) -> FloatArray:
    """Exact wrench of the actuators from the description's functions (eq. 5, 6)."""
    gains = current_gains(stage, air_gaps(stage, pose))
    result: FloatArray = force_kinematics_matrix(stage, pose) @ (gains * currents)
    return result


def actuator_stiffness(stage: Stage, currents: FloatArray, step: float = 1e-7) -> FloatArray:
    """``B_d dD/dX`` (plus the lever-arm change): d(actuator wrench)/d(pose)."""
    pose = stage.operating_pose
    k = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = step
        k[:, j] = (
            actuator_wrench(stage, pose + e, currents) - actuator_wrench(stage, pose - e, currents)
        ) / (2.0 * step)
    return k


def current_matrix(stage: Stage) -> FloatArray:
    """Wrench per coil ampere at the operating point, ``T diag(k_u)``."""
    pose = stage.operating_pose
    result: FloatArray = force_kinematics_matrix(stage, pose) @ np.diag(
        current_gains(stage, air_gaps(stage, pose))
    )
    return result


def step_response(
    stage: Stage, hover: FloatArray, delta: FloatArray, times: FloatArray
) -> FloatArray:
    """Pose deviation (n, 6) of the linear model after a current step ``delta`` at t = 0."""
    mass = stage.mass_matrix
    damping = damping_matrix(stage)
    stiffness = hydrostatic_stiffness(stage) + actuator_stiffness(stage, hover)
    system = np.zeros((13, 13))
    system[:6, 6:12] = np.eye(6)
    system[6:12, :6] = np.linalg.solve(mass, stiffness)
    system[6:12, 6:12] = np.linalg.solve(mass, damping)
    system[6:12, 12] = np.linalg.solve(mass, current_matrix(stage) @ delta)
    return np.array([scipy.linalg.expm(system * t)[:6, 12] for t in times])
