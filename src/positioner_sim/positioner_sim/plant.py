"""The plant's parameters packed for the kernels, static equilibria (eq. 12), linearization.

Everything is built from the stage description; the mismatch scales of
:class:`positioner_sim.config.Mismatch` are applied here, to the plant only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_description import Stage
from positioner_sim import dynamics as dyn
from positioner_sim.config import (
    DEFAULT_STOP_DAMPING_N_S_M,
    DEFAULT_STOP_STIFFNESS_N_M,
    Mismatch,
)
from positioner_sim.errors import SimError

FloatArray = npt.NDArray[np.float64]

STOP_DAMPING_RAMP_M = 0.5e-6
"""Penetration over which the stops' damping fades in (no force jump at touch-down)."""


@dataclass(frozen=True)
class PlantParams:
    """Arrays the kernels take: actuator table, cylinders, stop pads, scalars, disturbances."""

    act: FloatArray
    cyl: FloatArray
    pads: FloatArray
    par: FloatArray
    dist: FloatArray
    tau_s: float

    def kernel_args(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """``(act, cyl, pads, par, dist)`` in kernel argument order."""
        return self.act, self.cyl, self.pads, self.par, self.dist


def amplifier_time_constant(stage: Stage) -> float:
    """Time constant of the closed-loop current amplifier ``1 / (2 pi f_bw)`` [s].

    The amplifiers are current-controlled: a high-gain loop drives the coil voltage so that
    the current follows the command; the coil's own L/R (here ~0.5 ms) is inside that loop,
    so the closed loop behaves as a first-order lag at the loop bandwidth as long as the
    amplifier's voltage does not saturate (the driver's slew limit keeps L di/dt small).
    """
    return 1.0 / (2.0 * math.pi * stage.coils.amplifier_bandwidth_hz)


def stop_pads_body(stage: Stage) -> FloatArray:
    """Body-frame points of the four stop pads: the corners of the platen's underside [m]."""
    hx, hy = 0.5 * float(stage.platen_size_m[0]), 0.5 * float(stage.platen_size_m[1])
    z = stage.cylinder_top_body_z_m
    return np.array([[hx, hy, z], [-hx, hy, z], [-hx, -hy, z], [hx, -hy, z]])


def disturbance_table(rows: list[tuple[float, float, float, tuple[float, ...]]]) -> FloatArray:
    """Pack ``(start_s, frequency_hz, phase_rad, wrench)`` rows for the kernels."""
    table = np.zeros((len(rows), dyn.DIST_COLS))
    for k, (start, freq, phase, wrench) in enumerate(rows):
        table[k, :3] = (start, freq, phase)
        table[k, dyn.D_WRENCH :] = wrench
    return table


def build_params(
    stage: Stage,
    mismatch: Mismatch | None = None,
    stop_stiffness_n_m: float = DEFAULT_STOP_STIFFNESS_N_M,
    stop_damping_n_s_m: float = DEFAULT_STOP_DAMPING_N_S_M,
    dist: FloatArray | None = None,
) -> PlantParams:
    """Pack the stage (with ``mismatch`` applied to the plant) into kernel arrays."""
    mm = mismatch if mismatch is not None else Mismatch()
    arrays = stage.actuator_arrays
    act = np.zeros((len(stage.actuators), dyn.ACT_COLS))
    act[:, dyn.A_MAGNET : dyn.A_MAGNET + 3] = arrays.magnet_body_m
    act[:, dyn.A_DIR : dyn.A_DIR + 3] = arrays.force_dir
    act[:, dyn.A_NORMAL : dyn.A_NORMAL + 3] = arrays.coil_face_normal
    act[:, dyn.A_POINT : dyn.A_POINT + 3] = arrays.coil_face_point_m
    act[:, dyn.A_K_U0] = arrays.k_u0_n_a * mm.k_u_scale
    act[:, dyn.A_DECAY] = arrays.gap_decay_length_m
    buoy, damp = stage.buoyancy, stage.damping
    par = np.zeros(dyn.PAR_SIZE)
    par[dyn.P_MASS] = stage.mass_kg * mm.mass_scale
    par[dyn.P_IXX : dyn.P_IXX + 3] = stage.inertia_kg_m2 * mm.mass_scale
    par[dyn.P_GRAVITY] = stage.gravity_m_s2
    par[dyn.P_GAP0] = stage.air_gap_m
    par[dyn.P_CYL_TOP_Z] = stage.cylinder_top_body_z_m
    par[dyn.P_CYL_LENGTH] = buoy.cylinder_length_m
    par[dyn.P_CYL_RADIUS] = buoy.cylinder_radius_m
    par[dyn.P_RHO_G] = buoy.fluid_density_kg_m3 * stage.gravity_m_s2
    par[dyn.P_FLUID_Z] = stage.fluid_surface_z_m
    par[dyn.P_B_LIN : dyn.P_B_LIN + 3] = damp.linear_per_cylinder_n_s_m * mm.damping_scale
    par[dyn.P_B_ROT : dyn.P_B_ROT + 3] = damp.rotational_n_m_s_rad * mm.damping_scale
    par[dyn.P_B_QUAD : dyn.P_B_QUAD + 3] = damp.quadratic_per_cylinder_n_s2_m2 * mm.damping_scale
    par[dyn.P_D_COUPLE] = damp.couple_depth_m
    par[dyn.P_K_PAD] = stop_stiffness_n_m
    par[dyn.P_C_PAD] = stop_damping_n_s_m
    par[dyn.P_PAD_REST_Z] = float(stage.travel_lower[2]) + stage.cylinder_top_body_z_m
    par[dyn.P_PAD_RAMP] = STOP_DAMPING_RAMP_M
    par[dyn.P_DAMP_SCALE] = 1.0  # the fluid's viscous damping now (thermal drift: the kernel)
    return PlantParams(
        act=act,
        cyl=np.array(buoy.cylinder_positions_m, dtype=np.float64),
        pads=stop_pads_body(stage),
        par=par,
        dist=dist if dist is not None else np.zeros((0, dyn.DIST_COLS)),
        tau_s=amplifier_time_constant(stage),
    )


def state_vector(pose: npt.ArrayLike, velocity: npt.ArrayLike | None = None) -> FloatArray:
    """Kernel state (12,) from a pose and its derivative (linear velocity, Euler rates)."""
    p = np.asarray(pose, dtype=np.float64)
    v = np.zeros(6) if velocity is None else np.asarray(velocity, dtype=np.float64)
    if p.shape != (6,) or v.shape != (6,):
        raise SimError(f'pose and velocity must have shape (6,), got {p.shape}, {v.shape}')
    psi, phi = p[3], p[4]
    dpsi, dphi, dtheta = v[3], v[4], v[5]
    omega = np.array(
        [  # body angular velocity from Euler-angle rates (ZYX)
            dpsi - math.sin(phi) * dtheta,
            math.cos(psi) * dphi + math.sin(psi) * math.cos(phi) * dtheta,
            -math.sin(psi) * dphi + math.cos(psi) * math.cos(phi) * dtheta,
        ]
    )
    return np.concatenate([p, v[:3], omega])


def wrench_at(
    params: PlantParams,
    pose: npt.ArrayLike,
    currents: npt.ArrayLike,
    velocity: npt.ArrayLike | None = None,
    t: float = 0.0,
) -> FloatArray:
    """Net wrench on the platen [N, N m] at a state and coil currents (stator frame)."""
    out = np.zeros(6)
    dyn.net_wrench(
        t,
        state_vector(pose, velocity),
        np.asarray(currents, dtype=np.float64),
        *params.kernel_args(),
        out,
    )
    return out


def actuator_wrench_matrix(params: PlantParams, pose: npt.ArrayLike) -> FloatArray:
    """Wrench per ampere of each coil at ``pose``, shape (6, 8): ``T(pose) diag(k_u(D))``."""
    base = wrench_at(params, pose, np.zeros(8))
    matrix = np.empty((6, 8))
    for k in range(8):
        unit = np.zeros(8)
        unit[k] = 1.0
        matrix[:, k] = wrench_at(params, pose, unit) - base
    return matrix


def equilibrium_currents(
    stage: Stage, pose: npt.ArrayLike | None = None, mismatch: Mismatch | None = None
) -> FloatArray:
    """Coil currents that hold the platen static at ``pose`` with least coil power (eq. 12).

    Solves ``T K i = -(gravity + buoyancy)`` on the plant (exact force laws at ``pose``,
    default the operating pose) by the minimum-norm solution, which minimises ``sum i^2 R``.
    The pose must be off the end stops.
    """
    p = stage.operating_pose if pose is None else np.asarray(pose, dtype=np.float64)
    params = build_params(stage, mismatch)
    rest = wrench_at(params, p, np.zeros(8))
    if np.any(_pad_penetrations(params, p) >= -1e-12):
        raise SimError(f'pose {p} touches the end stops; no levitated equilibrium there')
    currents: FloatArray = np.linalg.pinv(actuator_wrench_matrix(params, p)) @ (-rest)
    return currents


def _pad_penetrations(params: PlantParams, pose: FloatArray) -> FloatArray:
    from positioner_description import rotation_matrix

    heights = pose[2] + params.pads @ rotation_matrix(pose[3:]).T[:, 2]
    result: FloatArray = params.par[dyn.P_PAD_REST_Z] - heights
    return result


@dataclass(frozen=True)
class Linearization:
    """``M_bar xdd = A xd + K x + B i`` about an equilibrium (paper eq. 10 in plant terms).

    ``A`` (6, 6) damping, ``K`` (6, 6) stiffness (the paper's ``B_d D`` plus hydrostatics),
    ``B`` (6, 8) wrench per coil ampere; ``M_bar`` (6, 6) the mass matrix seen by a wrench.
    """

    mass_matrix: FloatArray
    damping: FloatArray
    stiffness: FloatArray
    current_matrix: FloatArray


def _acceleration(
    params: PlantParams, pose: FloatArray, velocity: FloatArray, currents: FloatArray
) -> FloatArray:
    ds = np.zeros(12)
    dyn.derivative(0.0, state_vector(pose, velocity), currents, *params.kernel_args(), ds)
    out = ds[6:].copy()
    out[3:] = ds[9:]  # body angular acceleration == Euler acceleration at zero angular rate
    return out


def linearize(
    stage: Stage,
    pose: npt.ArrayLike | None = None,
    currents: npt.ArrayLike | None = None,
    mismatch: Mismatch | None = None,
    step: float = 1e-7,
) -> Linearization:
    """Numerical linearization of the plant by central differences (for small angles).

    Defaults: the operating pose and its equilibrium currents.
    """
    p = stage.operating_pose.copy() if pose is None else np.asarray(pose, dtype=np.float64)
    i0 = (
        equilibrium_currents(stage, p, mismatch)
        if currents is None
        else np.asarray(currents, dtype=np.float64)
    )
    params = build_params(stage, mismatch)
    v0 = np.zeros(6)
    mass = np.diag(
        np.concatenate([np.full(3, params.par[dyn.P_MASS]), params.par[dyn.P_IXX : dyn.P_IXX + 3]])
    )

    def jac(f: object, size: int, h: float) -> FloatArray:
        out = np.empty((6, size))
        for k in range(size):
            e = np.zeros(size)
            e[k] = h
            out[:, k] = (f(e) - f(-e)) / (2.0 * h)  # type: ignore[operator]
        return mass @ out

    return Linearization(
        mass_matrix=mass,
        damping=jac(lambda e: _acceleration(params, p, v0 + e, i0), 6, step),
        stiffness=jac(lambda e: _acceleration(params, p + e, v0, i0), 6, step),
        current_matrix=jac(lambda e: _acceleration(params, p, v0, i0 + e), 8, 1e-4),
    )
