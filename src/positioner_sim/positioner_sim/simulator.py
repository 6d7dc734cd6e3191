"""The simulator's public API: step one period at a time or run a batch of commands.

Sample ``k`` is taken at ``t_k = k / rate_hz``; sample 0 is the initial state. ``step(i)``
holds the currents ``i`` (zero-order hold) over ``[t_k, t_k+1)`` and returns sample ``k + 1``.
``run(I)`` is exactly ``len(I)`` calls of ``step`` (same numbers, bit for bit), in one
compiled loop.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np
import numpy.typing as npt

from positioner_description import Stage
from positioner_runtime.jit import njit
from positioner_sim import dynamics as dyn
from positioner_sim import lab, sensing
from positioner_sim.config import SimConfig
from positioner_sim.errors import SimError
from positioner_sim.lab import LabModel
from positioner_sim.plant import PlantParams, build_params, disturbance_table, state_vector
from positioner_sim.sensing import IntArray, SensorModel, sample_into

FloatArray = npt.NDArray[np.float64]
StatusArray = npt.NDArray[np.uint8]
PlantArgs = tuple[float | FloatArray, ...]
"""``limit .. dist`` of :func:`advance`."""
BLOCK_ROWS = 256
"""Samples of ``step`` whose readings share one (read-only) block of memory."""


@dataclass(frozen=True)
class SensorSample:
    """One sample of the six sensors: ``distance`` (6,) [m], ``status`` (6,) SensorStatus."""

    distance: FloatArray
    status: StatusArray
    sample_index: int
    time_s: float


@dataclass(frozen=True)
class BatchResult:
    """Samples 1..N of a batch: each array has one row per sample."""

    time_s: FloatArray
    distance: FloatArray
    status: StatusArray
    true_pose: FloatArray
    true_velocity: FloatArray
    applied_currents: FloatArray
    sample_index: npt.NDArray[np.int64]


def _fault_after(config: SimConfig) -> FloatArray:
    """(2, 8): per coil the onset of its open circuit (row 0) and of its short (row 1) [s]."""
    times = np.full((2, 8), np.inf)
    for fault in config.coil_faults:
        row = 0 if fault.kind == 'open' else 1
        times[row, fault.coil] = min(times[row, fault.coil], fault.start_s)
    return times


def source_digest(*modules: ModuleType) -> int:
    """A number that changes with the source files of ``modules`` (62 bits of their SHA-256)."""
    digest = hashlib.sha256()
    for module in modules:
        digest.update(Path(str(module.__file__)).read_bytes())
    return int.from_bytes(digest.digest()[:8], 'big') >> 2


def _advance_kernel(sources: int) -> Callable[..., int]:
    """The compiled simulation loop, for the kernel sources with digest ``sources``.

    numba's on-disk cache is invalidated only when the file that defines a function changes,
    yet the machine code of ``advance`` contains the kernels it calls from dynamics.py and
    sensing.py. ``sources`` is a closure constant, and closure constants are part of numba's
    cache key: editing those files recompiles ``advance`` instead of loading stale code.
    """

    @njit
    def advance(
        raw: FloatArray,
        first_index: int,
        row: int,
        poses: FloatArray,
        rates: FloatArray,
        currents: FloatArray,
        distance: FloatArray,
        status: StatusArray,
        out_row: int,
        limit: float,
        dt: float,
        tau: float,
        substeps: int,
        contact_substeps: int,
        s: FloatArray,
        cur: FloatArray,
        fault_after: FloatArray,
        act: FloatArray,
        cyl: FloatArray,
        pads: FloatArray,
        par: FloatArray,
        dist: FloatArray,
        env: FloatArray,
        optics: FloatArray,
        settings: FloatArray,
        faults: FloatArray,
        held: FloatArray,
        ring: FloatArray,
        counters: IntArray,
        noise: FloatArray,
        drops: FloatArray,
        spikes: FloatArray,
    ) -> int:
        """Periods ``first_index ..`` with the commands ``raw`` (n, coils), then each new sample.

        Commands saturate at ``+-limit``; returns how many did, or -1 (nothing done) if one is not
        finite. Row ``j`` of ``poses``, ``rates`` (pose derivative), ``currents`` is the state
        after period ``j``; its readings go to row ``out_row + j`` of ``distance`` and ``status``,
        drawing on row ``row + j`` of the sensors' draws (:func:`sample_into`); ``env`` is the
        lab plant's buffer (:func:`positioner_sim.lab.actuate`).
        """
        if sources == 0:  # never; references the digest, see above
            return -1
        n, coils = raw.shape
        for j in range(n):
            for c in range(coils):
                if not math.isfinite(raw[j, c]):
                    return -1
        work, rot = np.empty((dyn.WORK_ROWS, s.shape[0])), np.empty((3, 3))
        per_coil = np.empty((5, coils))  # one allocation for the per-coil scratch
        held_cmd, cmd, mean = per_coil[0], per_coil[1], per_coil[2]
        applied, gain = per_coil[3], per_coil[4]
        exact = np.empty(distance.shape[1])
        queue, draws, vib, changes = lab.views(env, coils)
        clipped = 0
        for j in range(n):
            for c in range(coils):
                if abs(raw[j, c]) > limit:
                    clipped += 1
                held_cmd[c] = min(max(raw[j, c], -limit), limit)
            lab.actuate(
                held_cmd,
                first_index + j,
                dt,
                env,
                queue,
                draws,
                vib,
                changes,
                tau,
                substeps,
                contact_substeps,
                s,
                cur,
                fault_after,
                act,
                cyl,
                pads,
                par,
                dist,
                work,
                rot,
                applied,
                gain,
                cmd,
                mean,
            )
            dyn.pose_rates(s, rates[j])
            poses[j, :] = s[:6]
            currents[j, :] = cur
            sample_into(
                poses[j],
                (first_index + j + 1) * dt,
                row + j,
                optics,
                settings,
                faults,
                held,
                ring,
                counters,
                noise,
                drops,
                spikes,
                rot,
                exact,
                distance[out_row + j],
                status[out_row + j],
            )
        return clipped

    return advance


_ADVANCE = _advance_kernel(source_digest(dyn, sensing, lab))


def _commands(currents: npt.ArrayLike) -> FloatArray:
    """The commands as the kernel's one argument type: float64, C order, writeable.

    (A read-only array is another numba type: it would compile the loop a second time.)
    """
    cmds = np.ascontiguousarray(currents, dtype=np.float64)
    return cmds if cmds.flags.writeable else cmds.copy()


class Simulator:
    """The positioner plant with its sensors, integrated at a fixed control period."""

    def __init__(self, stage: Stage, config: SimConfig | None = None) -> None:
        self.stage = stage
        self.config = config if config is not None else SimConfig()
        rows = [
            (d.start_s, d.frequency_hz, d.phase_rad, tuple(d.wrench))
            for d in self.config.disturbances
        ]
        self.params: PlantParams = build_params(
            stage,
            self.config.mismatch,
            self.config.stop_stiffness_n_m,
            self.config.stop_damping_n_s_m,
            disturbance_table(rows),
        )
        self._fault_after = _fault_after(self.config)
        self._inertia = self.params.par[dyn.P_MASS : dyn.P_IZZ + 1].copy()  # the schedule's 1
        self._dt = self.config.period_s
        self.current_limit_a = stage.coils.current_limit_a
        self.clipped_commands = 0
        self._state_rows = (np.empty((1, 6)), np.empty((1, 6)), np.empty((1, 8)))  # step's
        self.reset()

    # -- state -------------------------------------------------------------------------------
    def reset(
        self,
        pose: npt.ArrayLike | None = None,
        velocity: npt.ArrayLike | None = None,
        currents: npt.ArrayLike | None = None,
    ) -> SensorSample:
        """Back to sample 0; new random streams from the seed.

        ``pose``, ``velocity`` and the actual coil ``currents`` default to the config's initial
        values.
        """
        p = np.array(self.config.initial_pose if pose is None else pose, dtype=np.float64)
        v = np.array(
            self.config.initial_velocity if velocity is None else velocity, dtype=np.float64
        )
        if p.shape != (6,) or v.shape != (6,) or not np.all(np.isfinite(np.r_[p, v])):
            raise SimError(f'reset: pose and velocity must be 6 finite numbers, got {p}, {v}')
        i = np.array(
            self.config.initial_currents if currents is None else currents, dtype=np.float64
        )
        if i.shape != (8,) or not np.all(np.isfinite(i)):
            raise SimError(f'reset: currents must be 8 finite numbers, got {i}')
        self._state = state_vector(p, v)
        self._currents = i
        self._index = 0
        self._sensors = SensorModel(self.stage, self.config, p)
        self._lab = LabModel(self.config, i, self._inertia)
        distance, status = self._sensors.measure(p[None, :], 0)
        distance.setflags(write=False)
        status.setflags(write=False)
        self._sample = SensorSample(distance[0], status[0], 0, 0.0)
        self._block_row = BLOCK_ROWS  # no block of step readings yet
        self._rates = np.empty(6)  # pose derivative of the current state, kept by the kernel
        dyn.pose_rates(self._state, self._rates)
        self._plant: PlantArgs = (
            self.current_limit_a,
            self._dt,
            self.params.tau_s,
            self.config.substeps,
            self.config.contact_substeps,
            self._state,
            self._currents,
            self._fault_after,
            *self.params.kernel_args(),
        )
        return self._sample

    @property
    def time_s(self) -> float:
        """Time of the current sample [s]."""
        return self._index * self._dt

    @property
    def sample_index(self) -> int:
        """Index of the current sample."""
        return self._index

    @property
    def true_pose(self) -> FloatArray:
        """True pose (x, y, z, psi, phi, theta) [m, rad]."""
        return self._state[:6].copy()

    @property
    def true_velocity(self) -> FloatArray:
        """True pose derivative (linear velocity, Euler-angle rates) [m/s, rad/s]."""
        return self._rates.copy()

    @property
    def applied_currents(self) -> FloatArray:
        """Actual coil currents at the current sample [A] (after the amplifier lag)."""
        return self._currents.copy()

    def sample(self) -> SensorSample:
        """The sensor sample of the current time (the same object until the next step)."""
        return self._sample

    # -- stepping ----------------------------------------------------------------------------
    def step(self, currents: npt.ArrayLike) -> SensorSample:
        """Hold ``currents`` (8,) [A] for one period and return the next sample.

        Commands beyond the amplifier's ``current_limit_a`` saturate there (counted in
        ``clipped_commands``).
        """
        cmds = _commands(currents)
        if cmds.shape != (8,):
            raise self._bad(cmds, '(8,)')
        if self._block_row == BLOCK_ROWS:
            self._new_block()
        out = self._block_row
        sensors = self._sensors
        row = sensors.reserve(1)
        lab = self._lab
        if self._index >= lab.end:
            lab.reserve(self._index, 1)
        clipped = _ADVANCE(
            cmds.reshape(1, 8),
            self._index,
            row,
            *self._scratch,
            out,
            *self._plant,
            lab.buffer,
            *sensors.kernel_args,
        )
        if clipped < 0:
            sensors.unreserve(1)
            raise self._bad(cmds, '(8,)')
        self.clipped_commands += clipped
        self._index += 1
        self._rates = self._state_rows[1][0]
        self._block_row = out + 1
        distance, status = self._block
        self._sample = SensorSample(
            distance[out], status[out], self._index, self._index * self._dt
        )
        return self._sample

    def run(self, currents: npt.ArrayLike) -> BatchResult:
        """Apply each row of ``currents`` (N, 8) for one period; return samples 1..N."""
        cmds = _commands(currents)
        if cmds.ndim != 2 or cmds.shape[1] != 8:
            raise self._bad(cmds, '(N, 8)')
        n = len(cmds)
        poses, rates, currents_out = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 8))
        distance, status = np.empty((n, 6)), np.empty((n, 6), dtype=np.uint8)
        sensors = self._sensors
        row = sensors.reserve(n)
        self._lab.reserve(self._index, n)
        clipped = _ADVANCE(
            cmds,
            self._index,
            row,
            poses,
            rates,
            currents_out,
            distance,
            status,
            0,
            *self._plant,
            self._lab.buffer,
            *sensors.kernel_args,
        )
        if clipped < 0:
            sensors.unreserve(n)
            raise self._bad(cmds, '(N, 8)')
        self.clipped_commands += clipped
        indices = np.arange(self._index + 1, self._index + n + 1, dtype=np.int64)
        times = np.asarray(indices * self._dt, dtype=np.float64)
        for array in (times, distance, status, poses, rates, currents_out, indices):
            array.setflags(write=False)  # results are records: shared, never edited
        self._index += n
        if n:
            self._rates = rates[-1]
            self._sample = SensorSample(distance[-1], status[-1], self._index, float(times[-1]))
        return BatchResult(times, distance, status, poses, rates, currents_out, indices)

    @staticmethod
    def _bad(cmds: FloatArray, want: str) -> SimError:
        return SimError(f'coil currents must be finite with shape {want}, got {cmds.shape}')

    def _new_block(self) -> None:
        """Fresh memory for the next BLOCK_ROWS samples of ``step`` (read-only to callers)."""
        distance = np.empty((BLOCK_ROWS, 6))
        status = np.empty((BLOCK_ROWS, 6), dtype=np.uint8)
        self._scratch = (*self._state_rows, distance, status)
        views = distance.view(), status.view()
        for view in views:
            view.flags.writeable = False
        self._block = views
        self._block_row = 0


def warm_up(stage: Stage | None = None) -> None:
    """Compile (or load from numba's on-disk cache) every kernel of the simulator.

    Steps, runs and samples a simulator with sensor faults, a disturbance and a coil fault,
    and one of the lab plant (with a delay of half a period), and computes an equilibrium and
    a linearization (the plant's kernels): afterwards the first ``step`` of any simulator runs
    at full speed.
    """
    from positioner_description import load_stage
    from positioner_sim.config import CoilFault, SensorFault, WrenchDisturbance
    from positioner_sim.plant import equilibrium_currents, linearize

    stage = stage if stage is not None else load_stage()
    hover = equilibrium_currents(stage)
    linearize(stage)
    config = SimConfig(
        latency_samples=1,
        disturbances=(WrenchDisturbance('constant', (0.0,) * 6),),
        sensor_faults=(SensorFault('dropout', 0), SensorFault('stuck', 1)),
        coil_faults=(CoilFault(0),),
    )
    for plant in (config, SimConfig(plant_profile='lab', actuation_delay_s=0.5e-3)):
        sim = Simulator(stage, plant)
        sim.step(hover)
        sim.run(np.tile(hover, (2, 1)))
        _ = sim.true_velocity
