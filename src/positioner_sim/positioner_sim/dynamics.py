"""The plant's equations of motion: compiled kernels (numba) with a pure-Python fallback.

Rigid-body dynamics of the platen (paper eq. 7, 8 -- but derived from the physics of each part
rather than copied from the linear model):

* state ``s`` (12,): position of the centre of mass (3, stator frame), Euler angles
  ``(psi, phi, theta)`` with ``R = Rz(theta) Ry(phi) Rx(psi)``, linear velocity (3, stator
  frame), angular velocity ``omega`` (3, body frame). Newton for the translation, Euler's
  equations ``I domega = tau_b - omega x I omega`` for the rotation, and the exact kinematic map
  from ``omega`` to the Euler-angle rates.
* gravity ``-M g`` at the centre of mass.
* buoyancy of each cylinder from its immersion: the horizontal fluid surface cuts the (tilted)
  cylinder; the immersed volume and the centroid of the immersed part are computed in closed
  form and the force ``rho g V`` acts there. Hydrostatic stiffness in z, and the tilt
  restoring (water-plane) and destabilising (centre of buoyancy below the centre of mass)
  torques therefore emerge instead of being assumed.
* linear damping (eq. 3) and quadratic drag (eq. 1-2) of each cylinder at its centre of drag,
  ``couple_depth_m`` below the centre of mass, from the velocity of that point in the cylinder's
  (body) axes; plus rotational damping. The lever arm of the drag point yields the paper's
  ``d_couple`` terms. NOTE: the paper's two coupling terms in eq. 7 (``+4 b_y ydot d_couple``
  for psi and ``+4 b_x xdot d_couple`` for phi) disagree with each other: with the drag point
  below the centre of mass, a lateral drag ``-b_x xdot`` at depth ``d`` gives ``+b_x d xdot``
  about y but ``-b_y d ydot`` about x (right-hand rule). We follow the physics: the psi
  coupling is ``-4 b_y d ydot``, the phi coupling ``+4 b_x d xdot``, and the reciprocal terms
  (rotation moving the drag point: ``+4 b_x d phidot`` on x, ``-4 b_y d psidot`` on y, extra
  rotational damping ``4 b d^2``) appear too.
* actuators (eq. 5, 6): force ``k_u(g) i`` along each coil's fixed force direction at the
  magnet's current position; the air gap ``g`` and the lever arm follow the pose exactly.
* end stops: four pads under the platen's corners meet a rigid floor at ``z = travel_lower``;
  a stiff, damped, unilateral contact that never pulls (see :func:`_stops`).
* external wrench disturbances: rows ``(t_start, f_hz, phase, w0..w5)``; a row adds
  ``w sin(2 pi f (t - t_start) + phase)`` (or ``w`` when ``f == 0``) for ``t >= t_start``.
* the lab plant (:mod:`positioner_sim.lab`): floor vibration as the base acceleration of the
  stator frame, ``-a_b(t)`` added to the platen's (the force ``-M a_b`` at the centre of mass;
  interpolated from a table of samples, in :func:`step`); a
  per-coil gain factor on the currents (force ripple, thermal drift of k_u); the viscous
  damping scaled by ``par[P_DAMP_SCALE]`` (thermal drift of the fluid). The ideal plant has an
  empty table and factors of exactly 1.

Coil currents follow a first-order lag (the closed-loop current amplifier) that is solved
exactly; within each RK4 sub-step the exact mean current over the sub-step is used, so the
momentum the amplifier transient delivers is exact (force is linear in current).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from positioner_runtime.jit import njit

FloatArray = npt.NDArray[np.float64]

# Layout of the scalar parameter vector ``par``.
P_MASS, P_IXX, P_IYY, P_IZZ, P_GRAVITY, P_GAP0 = 0, 1, 2, 3, 4, 5
P_CYL_TOP_Z, P_CYL_LENGTH, P_CYL_RADIUS, P_RHO_G, P_FLUID_Z = 6, 7, 8, 9, 10
P_B_LIN, P_B_ROT, P_B_QUAD, P_D_COUPLE = 11, 14, 17, 20
P_K_PAD, P_C_PAD, P_PAD_REST_Z, P_PAD_RAMP, P_DAMP_SCALE = 21, 22, 23, 24, 25
PAR_SIZE = 26
# Columns of the actuator table ``act`` (one row per coil).
A_MAGNET, A_DIR, A_NORMAL, A_POINT, A_K_U0, A_DECAY = 0, 3, 6, 9, 12, 13
ACT_COLS = 14
# Columns of the disturbance table ``dist``.
D_START, D_FREQ, D_PHASE, D_WRENCH = 0, 1, 2, 3
DIST_COLS = 9
# Layout of the head of the lab plant's buffer ``env`` (positioner_sim.lab.LabModel): settings,
# then counters and the row counts of the command queue, the draws, the vibration table and
# the plant schedule (positioner_sim.schedule) that follow the head in the same buffer, and the
# start-of-run mass and inertias (E_BASE_MASS .. + 3) the schedule scales.
E_DELAY_PERIODS, E_DELAY_FRACTION, E_CURRENT_NOISE, E_RIPPLE = 0, 1, 2, 3
E_KU_DRIFT, E_DAMP_DRIFT, E_DRIFT_TAU, E_VIB_RATE, E_VIB_FIRST = 4, 5, 6, 7, 8
E_FIRST_PERIOD, E_QUEUE_HEAD, E_QUEUE_ROWS, E_DRAW_ROWS, E_VIB_ROWS = 9, 10, 11, 12, 13
E_SCHEDULE_ROWS, E_BASE_MASS = 14, 15
ENV_SIZE = 19
# Columns of the plant schedule's table (positioner_sim.schedule) and its parameter codes.
C_PARAMETER, C_FACTOR, C_START, C_RAMP = 0, 1, 2, 3
SCHEDULE_COLS = 4
SCHEDULE_MASS, SCHEDULE_K_U, SCHEDULE_VISCOUS_DAMPING = 0, 1, 2


@njit
def rotation(psi: float, phi: float, theta: float, rot: FloatArray) -> None:
    """Fill ``rot`` (3, 3) with ``Rz(theta) @ Ry(phi) @ Rx(psi)`` (body to stator)."""
    cx, sx = math.cos(psi), math.sin(psi)
    cy, sy = math.cos(phi), math.sin(phi)
    cz, sz = math.cos(theta), math.sin(theta)
    rot[0, 0] = cz * cy
    rot[0, 1] = cz * sy * sx - sz * cx
    rot[0, 2] = cz * sy * cx + sz * sx
    rot[1, 0] = sz * cy
    rot[1, 1] = sz * sy * sx + cz * cx
    rot[1, 2] = sz * sy * cx - cz * sx
    rot[2, 0] = -sy
    rot[2, 1] = cy * sx
    rot[2, 2] = cy * cx


@njit
def _apply(arm: FloatArray, fx: float, fy: float, fz: float, wrench: FloatArray) -> None:
    """Add force ``(fx, fy, fz)`` applied at lever arm ``arm`` (from the centre of mass)."""
    wrench[0] += fx
    wrench[1] += fy
    wrench[2] += fz
    wrench[3] += arm[1] * fz - arm[2] * fy
    wrench[4] += arm[2] * fx - arm[0] * fz
    wrench[5] += arm[0] * fy - arm[1] * fx


@njit
def _body_to_world(rot: FloatArray, bx: float, by: float, bz: float, out: FloatArray) -> None:
    for r in range(3):
        out[r] = rot[r, 0] * bx + rot[r, 1] * by + rot[r, 2] * bz


@njit
def _actuators(
    s: FloatArray,
    rot: FloatArray,
    cur: FloatArray,
    act: FloatArray,
    par: FloatArray,
    wrench: FloatArray,
    arm: FloatArray,
) -> None:
    """Eq. 5, 6: ``k_u(g) i`` along each coil's direction, at the magnet, exact in the pose."""
    for k in range(act.shape[0]):
        if cur[k] == 0.0:
            continue
        _body_to_world(rot, act[k, A_MAGNET], act[k, A_MAGNET + 1], act[k, A_MAGNET + 2], arm)
        gap = 0.0
        for r in range(3):
            gap += (s[r] + arm[r] - act[k, A_POINT + r]) * act[k, A_NORMAL + r]
        gain = act[k, A_K_U0] * math.exp(-(gap - par[P_GAP0]) / act[k, A_DECAY])
        f = gain * cur[k]
        _apply(arm, f * act[k, A_DIR], f * act[k, A_DIR + 1], f * act[k, A_DIR + 2], wrench)


@njit
def _buoyancy(
    s: FloatArray,
    rot: FloatArray,
    cyl: FloatArray,
    par: FloatArray,
    wrench: FloatArray,
    arm: FloatArray,
) -> None:
    """Archimedes per cylinder: volume and centroid of the part below the fluid surface.

    In body axes the surface is the plane ``n . x = h`` with ``n = R^T e_z``. Along the
    cylinder's generator at disc offset ``(u, w)`` the immersed length is
    ``l(u, w) = l0 + a u + c w`` (``a = -n_x / n_z``, ``c = -n_y / n_z``), hence, while the
    surface cuts neither end cap, ``V = A l0`` and the centroid lies at
    ``(a r^2 / (4 l0), c r^2 / (4 l0), bottom + l0 / 2 + (a^2 + c^2) r^2 / (8 l0))`` from the
    bottom centre. A fully immersed cylinder buoys at its middle; the partly-capped cases lie
    far outside the travel and are approximated by these two.
    """
    nx, ny, nz = rot[2, 0], rot[2, 1], rot[2, 2]
    length, radius = par[P_CYL_LENGTH], par[P_CYL_RADIUS]
    area = math.pi * radius * radius
    bottom = par[P_CYL_TOP_Z] - length
    height = par[P_FLUID_Z] - s[2]
    a, c = -nx / nz, -ny / nz
    for k in range(cyl.shape[0]):
        cx, cy = cyl[k, 0], cyl[k, 1]
        l0 = (height - nx * cx - ny * cy) / nz - bottom
        if l0 <= 0.0:
            continue
        if l0 >= length:
            volume = area * length
            bx, by, bz = cx, cy, bottom + 0.5 * length
        else:
            volume = area * l0
            spread = radius * radius / l0
            bx = cx + 0.25 * a * spread
            by = cy + 0.25 * c * spread
            bz = bottom + 0.5 * l0 + 0.125 * (a * a + c * c) * spread
        _body_to_world(rot, bx, by, bz, arm)
        _apply(arm, 0.0, 0.0, par[P_RHO_G] * volume, wrench)


@njit
def _damping(
    s: FloatArray,
    rot: FloatArray,
    cyl: FloatArray,
    par: FloatArray,
    wrench: FloatArray,
    arm: FloatArray,
) -> None:
    """Linear (eq. 3) and quadratic (eq. 1-2) drag of each cylinder at its centre of drag."""
    wx = rot[0, 0] * s[9] + rot[0, 1] * s[10] + rot[0, 2] * s[11]
    wy = rot[1, 0] * s[9] + rot[1, 1] * s[10] + rot[1, 2] * s[11]
    wz = rot[2, 0] * s[9] + rot[2, 1] * s[10] + rot[2, 2] * s[11]
    depth = par[P_D_COUPLE]
    for k in range(cyl.shape[0]):
        _body_to_world(rot, cyl[k, 0], cyl[k, 1], -depth, arm)
        vx = s[6] + wy * arm[2] - wz * arm[1]
        vy = s[7] + wz * arm[0] - wx * arm[2]
        vz = s[8] + wx * arm[1] - wy * arm[0]
        fx = fy = fz = 0.0
        for j in range(3):  # velocity and drag in the cylinder's (body) axes
            vb = rot[0, j] * vx + rot[1, j] * vy + rot[2, j] * vz
            fb = -par[P_B_LIN + j] * par[P_DAMP_SCALE] * vb - par[P_B_QUAD + j] * abs(vb) * vb
            fx += rot[0, j] * fb
            fy += rot[1, j] * fb
            fz += rot[2, j] * fb
        _apply(arm, fx, fy, fz, wrench)
    viscous = par[P_DAMP_SCALE]
    tb0 = -par[P_B_ROT] * viscous * s[9]  # rotational damping, body axes
    tb1 = -par[P_B_ROT + 1] * viscous * s[10]
    tb2 = -par[P_B_ROT + 2] * viscous * s[11]
    for r in range(3):
        wrench[3 + r] += rot[r, 0] * tb0 + rot[r, 1] * tb1 + rot[r, 2] * tb2


@njit
def _stops(
    s: FloatArray,
    rot: FloatArray,
    pads: FloatArray,
    par: FloatArray,
    wrench: FloatArray,
    arm: FloatArray,
) -> None:
    """Unilateral, damped contact of the corner pads with the floor at the lower z travel.

    ``f = max(0, k p + c min(1, p / p_ramp) dp/dt)`` for penetration ``p > 0``: the damping
    fades in over the first ``p_ramp`` of penetration (as in Hunt-Crossley contact), so the
    force has no jump at touch-down that the integrator would have to resolve.
    """
    wx = rot[0, 0] * s[9] + rot[0, 1] * s[10] + rot[0, 2] * s[11]
    wy = rot[1, 0] * s[9] + rot[1, 1] * s[10] + rot[1, 2] * s[11]
    for k in range(pads.shape[0]):
        _body_to_world(rot, pads[k, 0], pads[k, 1], pads[k, 2], arm)
        penetration = par[P_PAD_REST_Z] - (s[2] + arm[2])
        if penetration <= 0.0:
            continue
        rate = -(s[8] + wx * arm[1] - wy * arm[0])
        ramp = min(1.0, penetration / par[P_PAD_RAMP])
        fz = par[P_K_PAD] * penetration + ramp * par[P_C_PAD] * rate
        if fz > 0.0:
            _apply(arm, 0.0, 0.0, fz, wrench)


@njit
def _disturbance(t: float, dist: FloatArray, wrench: FloatArray) -> None:
    for k in range(dist.shape[0]):
        if t < dist[k, D_START]:
            continue
        scale = 1.0
        if dist[k, D_FREQ] > 0.0:
            scale = math.sin(
                2.0 * math.pi * dist[k, D_FREQ] * (t - dist[k, D_START]) + dist[k, D_PHASE]
            )
        for r in range(6):
            wrench[r] += scale * dist[k, D_WRENCH + r]


@njit
def vibration_into(t: float, vib: FloatArray, env: FloatArray, ds: FloatArray) -> None:
    """Add ``-a_b(t)`` to the acceleration in ``ds``: the floor's, seen in the stator frame.

    (The force ``-M a_b`` at the centre of mass, over the mass ``M``.)

    ``vib`` (rows, 3) holds ``a_b`` at the grid times ``g / env[E_VIB_RATE]`` for the grid
    indices ``g = env[E_VIB_FIRST] + row``; linear interpolation between them. The grid
    position comes from ``t`` alone, so every buffer of the same samples gives the same bits.
    """
    position = t * env[E_VIB_RATE]
    grid = math.floor(position)
    frac = position - grid
    row = int(grid - env[E_VIB_FIRST])
    for i in range(3):
        low = vib[row, i]
        ds[6 + i] -= low + frac * (vib[row + 1, i] - low)


@njit
def _derivative(
    t: float,
    s: FloatArray,
    cur: FloatArray,
    act: FloatArray,
    cyl: FloatArray,
    pads: FloatArray,
    par: FloatArray,
    dist: FloatArray,
    ds: FloatArray,
    rot: FloatArray,
    wrench: FloatArray,
    arm: FloatArray,
) -> None:
    """:func:`derivative`; leaves the net wrench (:func:`net_wrench`) in ``wrench`` (6,).

    Scratch: ``rot`` (3, 3), ``arm`` (3,). The force terms are called from here directly
    (one call level less per RK4 stage; see the Speed section of the package README).
    """
    psi, phi, theta = s[3], s[4], s[5]
    rotation(psi, phi, theta, rot)
    for r in range(6):
        wrench[r] = 0.0
    wrench[2] = -par[P_MASS] * par[P_GRAVITY]
    _actuators(s, rot, cur, act, par, wrench, arm)
    _buoyancy(s, rot, cyl, par, wrench, arm)
    _damping(s, rot, cyl, par, wrench, arm)
    _stops(s, rot, pads, par, wrench, arm)
    _disturbance(t, dist, wrench)
    p, q, r = s[9], s[10], s[11]
    # Euler-angle rates from the body angular velocity (ZYX convention).
    sx, cx = math.sin(psi), math.cos(psi)
    cy, ty = math.cos(phi), math.tan(phi)
    mix = q * sx + r * cx
    for k in range(3):
        ds[k] = s[6 + k]
        ds[6 + k] = wrench[k] / par[P_MASS]
    ds[3] = p + mix * ty
    ds[4] = q * cx - r * sx
    ds[5] = mix / cy
    # Torque into body axes, then Euler's equations.
    t0 = rot[0, 0] * wrench[3] + rot[1, 0] * wrench[4] + rot[2, 0] * wrench[5]
    t1 = rot[0, 1] * wrench[3] + rot[1, 1] * wrench[4] + rot[2, 1] * wrench[5]
    t2 = rot[0, 2] * wrench[3] + rot[1, 2] * wrench[4] + rot[2, 2] * wrench[5]
    ixx, iyy, izz = par[P_IXX], par[P_IYY], par[P_IZZ]
    ds[9] = (t0 - (izz - iyy) * q * r) / ixx
    ds[10] = (t1 - (ixx - izz) * r * p) / iyy
    ds[11] = (t2 - (iyy - ixx) * p * q) / izz


@njit
def net_wrench(
    t: float,
    s: FloatArray,
    cur: FloatArray,
    act: FloatArray,
    cyl: FloatArray,
    pads: FloatArray,
    par: FloatArray,
    dist: FloatArray,
    wrench: FloatArray,
) -> None:
    """Total force and torque about the centre of mass, stator frame, into ``wrench`` (6,)."""
    ds, rot = np.empty(s.shape[0]), np.empty((3, 3))
    _derivative(t, s, cur, act, cyl, pads, par, dist, ds, rot, wrench, np.empty(3))


@njit
def derivative(
    t: float,
    s: FloatArray,
    cur: FloatArray,
    act: FloatArray,
    cyl: FloatArray,
    pads: FloatArray,
    par: FloatArray,
    dist: FloatArray,
    ds: FloatArray,
) -> None:
    """``ds = d s / d t``: Newton, Euler's equations and the Euler-angle kinematics."""
    rot = np.empty((3, 3))
    _derivative(t, s, cur, act, cyl, pads, par, dist, ds, rot, np.empty(6), np.empty(3))


WORK_ROWS = 6
"""Rows of the integrator's scratch (12,) vectors: k1..k4, the stage point, the wrench."""


@njit
def step(
    s: FloatArray,
    cur: FloatArray,
    cmd: FloatArray,
    t0: float,
    dt: float,
    tau: float,
    substeps: int,
    act: FloatArray,
    cyl: FloatArray,
    pads: FloatArray,
    par: FloatArray,
    dist: FloatArray,
    vib: FloatArray,
    env: FloatArray,
    gain: FloatArray,
    work: FloatArray,
    rot: FloatArray,
    mean: FloatArray,
) -> None:
    """Advance ``s`` and the coil currents ``cur`` by one control period ``dt`` (in place).

    The commanded currents ``cmd`` are held (ZOH). Each coil's current obeys
    ``di/dt = (cmd - i) / tau``, solved exactly: ``i(t) = cmd + (i0 - cmd) exp(-t / tau)``.
    The period is split into ``substeps`` classical RK4 steps; each uses the exact mean of
    ``i(t)`` over its sub-interval, times the coil's force factor ``gain`` (coils,) (force
    ripple, k_u drift; 1 on the ideal plant). Scratch: ``work`` (WORK_ROWS, 12), ``rot``
    (3, 3), ``mean`` (coils,).
    """
    n = s.shape[0]
    h = dt / substeps
    k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4]
    wrench, arm = work[5, :6], work[5, 6:9]
    decay_h = math.exp(-h / tau)
    for j in range(substeps):
        t = t0 + j * h
        for c in range(cur.shape[0]):
            gap = cur[c] - cmd[c]
            mean[c] = (cmd[c] + gap * tau * (1.0 - decay_h) / h) * gain[c]
            cur[c] = cmd[c] + gap * decay_h
        shaking = vib.shape[0] > 0  # the floor's acceleration, the same at any state
        _derivative(t, s, mean, act, cyl, pads, par, dist, k1, rot, wrench, arm)
        if shaking:
            vibration_into(t, vib, env, k1)
        for i in range(n):
            tmp[i] = s[i] + 0.5 * h * k1[i]
        _derivative(t + 0.5 * h, tmp, mean, act, cyl, pads, par, dist, k2, rot, wrench, arm)
        if shaking:
            vibration_into(t + 0.5 * h, vib, env, k2)
        for i in range(n):
            tmp[i] = s[i] + 0.5 * h * k2[i]
        _derivative(t + 0.5 * h, tmp, mean, act, cyl, pads, par, dist, k3, rot, wrench, arm)
        if shaking:
            vibration_into(t + 0.5 * h, vib, env, k3)
        for i in range(n):
            tmp[i] = s[i] + h * k3[i]
        _derivative(t + h, tmp, mean, act, cyl, pads, par, dist, k4, rot, wrench, arm)
        if shaking:
            vibration_into(t + h, vib, env, k4)
        for i in range(n):
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit
def pose_rates(s: FloatArray, out: FloatArray) -> None:
    """``out`` (6,) = linear velocity and Euler-angle rates, the derivative of the pose."""
    psi, phi = s[3], s[4]
    p, q, r = s[9], s[10], s[11]
    sx, cx = math.sin(psi), math.cos(psi)
    mix = q * sx + r * cx
    out[0], out[1], out[2] = s[6], s[7], s[8]
    out[3] = p + mix * math.tan(phi)
    out[4] = q * cx - r * sx
    out[5] = mix / math.cos(phi)


@njit
def near_contact(
    s: FloatArray, pads: FloatArray, par: FloatArray, dt: float, rot: FloatArray, arm: FloatArray
) -> bool:
    """True when a pad may touch or leave the floor within about two periods.

    That is when its height above (or depth below) the floor is less than the distance its
    vertical velocity covers in two periods: an impact, a bounce or a lift-off in progress.
    A platen resting still on its stops, or levitated far above them, is not near contact.
    Scratch: ``rot`` (3, 3), ``arm`` (3,).
    """
    rotation(s[3], s[4], s[5], rot)
    wx = rot[0, 0] * s[9] + rot[0, 1] * s[10] + rot[0, 2] * s[11]
    wy = rot[1, 0] * s[9] + rot[1, 1] * s[10] + rot[1, 2] * s[11]
    for k in range(pads.shape[0]):
        _body_to_world(rot, pads[k, 0], pads[k, 1], pads[k, 2], arm)
        height = s[2] + arm[2] - par[P_PAD_REST_Z]
        speed = s[8] + wx * arm[1] - wy * arm[0]
        if abs(height) < 2.0 * abs(speed) * dt:
            return True
    return False


@njit
def period(
    s: FloatArray,
    cur: FloatArray,
    held: FloatArray,
    t0: float,
    dt: float,
    tau: float,
    substeps: int,
    contact_substeps: int,
    fault_after: FloatArray,
    act: FloatArray,
    cyl: FloatArray,
    pads: FloatArray,
    par: FloatArray,
    dist: FloatArray,
    vib: FloatArray,
    env: FloatArray,
    gain: FloatArray,
    work: FloatArray,
    rot: FloatArray,
    cmd: FloatArray,
    mean: FloatArray,
) -> None:
    """Integrate one period from ``t0`` with the commands ``held`` (coils,), in place.

    ``vib``, ``env``, ``gain``: the lab plant's vibration table, settings and per-coil force
    factors (:func:`step`).

    ``fault_after`` (2, coils): a coil whose open-circuit time (row 0) has been reached at
    ``t0`` carries no current from then on; one whose short time (row 1) has been reached
    carries its current but makes no force (force factor 0). A period in which a stop pad may
    make or break contact uses ``contact_substeps`` sub-steps: the contact force is stiff and
    switches on abruptly, which RK4 resolves only with short steps (see :func:`near_contact`).
    Scratch: ``work`` (WORK_ROWS, 12), ``rot`` (3, 3), ``cmd`` and ``mean`` (coils,).
    """
    for c in range(cur.shape[0]):
        if t0 >= fault_after[0, c]:
            cmd[c] = 0.0
            cur[c] = 0.0
        else:
            cmd[c] = held[c]
        if t0 >= fault_after[1, c]:
            gain[c] = 0.0
    n = contact_substeps if near_contact(s, pads, par, dt, rot, work[5, 6:9]) else substeps
    step(s, cur, cmd, t0, dt, tau, n, act, cyl, pads, par, dist, vib, env, gain, work, rot, mean)
