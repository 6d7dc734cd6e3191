"""Linear fluid damping of the platen at the operating point (paper eq. 3, 7).

Each cylinder drags at its centre of drag, ``couple_depth_m`` below the centre of mass, with
the linear coefficients of eq. 3 in the cylinder's (body) axes; the fluid adds a rotational
damping about each axis. The matrix ``A`` of eq. 10 follows from the lever arm of each drag
point instead of being copied from eq. 7: with the drag point below the centre of mass a
lateral drag ``-b_x xdot`` gives ``+b_x d xdot`` about y (the paper's phi term) but
``-b_y d ydot`` about x (the right-hand rule; the paper prints ``+4 b_y d ydot`` in the psi
row). The reciprocal terms (a rotation moving the drag point) and the extra rotational damping
``b d^2`` and ``b r^2`` appear too. The simulator's plant computes the same drag point by
point; its numerical linearization agrees with :func:`damping_matrix`.
"""

from __future__ import annotations

import numpy as np

from positioner_description.stage import FloatArray, Stage


def drag_points_body(stage: Stage) -> FloatArray:
    """Centres of drag of the cylinders from the centre of mass, body frame, (n, 3) [m]."""
    xy = np.asarray(stage.buoyancy.cylinder_positions_m, dtype=np.float64)
    depth = np.full((xy.shape[0], 1), -stage.damping.couple_depth_m)
    result: FloatArray = np.hstack([xy, depth])
    return result


def point_velocity_jacobian(arm: FloatArray) -> FloatArray:
    """``J`` (3, 6) with ``v_point = J (v, omega)`` for a point at lever arm ``arm`` [m].

    ``v_point = v + omega x arm``; ``J.T`` maps a force at the point to the wrench about the
    centre of mass, ``(f, arm x f)``.
    """
    rx, ry, rz = (float(a) for a in arm)
    cross = np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]])
    result: FloatArray = np.hstack([np.eye(3), -cross])
    return result


def damping_matrix(stage: Stage) -> FloatArray:
    """``A`` of eq. 10 at the operating point (small angles), (6, 6) [N s/m, N m s/rad].

    ``A = -sum_k J_k^T diag(b_lin) J_k - diag(b_rot)`` over the cylinders' drag points
    (:func:`drag_points_body`, :func:`point_velocity_jacobian`): eq. 3's linear drag and
    eq. 7's ``d_couple`` coupling, with the physical sign of the psi row (``-4 b_y d``).
    """
    b_lin = np.diag(np.asarray(stage.damping.linear_per_cylinder_n_s_m, dtype=np.float64))
    a = -np.diag(np.concatenate([np.zeros(3), stage.damping.rotational_n_m_s_rad]))
    for arm in drag_points_body(stage):
        jac = point_velocity_jacobian(arm)
        a -= jac.T @ b_lin @ jac
    result: FloatArray = a
    return result
