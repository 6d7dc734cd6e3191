"""The simulator's public API: step one period at a time or run a batch of commands.

Sample ``k`` is taken at ``t_k = k / rate_hz``; sample 0 is the initial state. ``step(i)``
holds the currents ``i`` (zero-order hold) over ``[t_k, t_k+1)`` and returns sample ``k + 1``.
``run(I)`` is exactly ``len(I)`` calls of ``step`` (same numbers, bit for bit), in one
compiled loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_description import Stage
from positioner_sim import dynamics as dyn
from positioner_sim.config import SimConfig
from positioner_sim.errors import SimError
from positioner_sim.plant import PlantParams, build_params, disturbance_table, state_vector
from positioner_sim.sensing import SensorModel

FloatArray = npt.NDArray[np.float64]
StatusArray = npt.NDArray[np.uint8]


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


def _open_after(config: SimConfig) -> FloatArray:
    times = np.full(8, np.inf)
    for fault in config.coil_faults:
        times[fault.coil] = min(times[fault.coil], fault.start_s)
    return times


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
        self._open_after = _open_after(self.config)
        self.current_limit_a = stage.coils.current_limit_a
        self.clipped_commands = 0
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
        distance, status = self._sensors.measure(p[None, :], np.zeros(1))
        distance.setflags(write=False)
        status.setflags(write=False)
        self._sample = SensorSample(distance[0], status[0], 0, 0.0)
        return self._sample

    @property
    def time_s(self) -> float:
        """Time of the current sample [s]."""
        return self._index * self.config.period_s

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
        out = np.empty(6)
        dyn.pose_rates(self._state, out)
        return out

    @property
    def applied_currents(self) -> FloatArray:
        """Actual coil currents at the current sample [A] (after the amplifier lag)."""
        return self._currents.copy()

    def sample(self) -> SensorSample:
        """The sensor sample of the current time (the same object until the next step)."""
        return self._sample

    # -- stepping ----------------------------------------------------------------------------
    def _commands(self, currents: npt.ArrayLike, batch: bool) -> FloatArray:
        cmds = np.array(currents, dtype=np.float64)
        ok = cmds.ndim == 2 and cmds.shape[1] == 8 if batch else cmds.shape == (8,)
        if not ok or not np.all(np.isfinite(cmds)):
            want = '(N, 8)' if batch else '(8,)'
            raise SimError(f'coil currents must be finite with shape {want}, got {cmds.shape}')
        limit = self.current_limit_a
        over = np.abs(cmds) > limit
        self.clipped_commands += int(np.count_nonzero(over))
        return np.ascontiguousarray(np.clip(cmds, -limit, limit).reshape(-1, 8))

    def step(self, currents: npt.ArrayLike) -> SensorSample:
        """Hold ``currents`` (8,) [A] for one period and return the next sample.

        Commands beyond the amplifier's ``current_limit_a`` saturate there (counted in
        ``clipped_commands``).
        """
        return self._advance(self._commands(currents, False)).sample

    def run(self, currents: npt.ArrayLike) -> BatchResult:
        """Apply each row of ``currents`` (N, 8) for one period; return samples 1..N."""
        return self._advance(self._commands(currents, True)).batch

    def _advance(self, cmds: FloatArray) -> _Advance:
        n = len(cmds)
        poses, rates, currents = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 8))
        dyn.run(
            self._state,
            self._currents,
            cmds,
            self._index,
            self.config.period_s,
            self.params.tau_s,
            self.config.substeps,
            self.config.contact_substeps,
            self._open_after,
            *self.params.kernel_args(),
            poses,
            rates,
            currents,
        )
        indices = np.arange(self._index + 1, self._index + n + 1, dtype=np.int64)
        times = np.asarray(indices * self.config.period_s, dtype=np.float64)
        distance, status = self._sensors.measure(poses, times)
        for array in (times, distance, status, poses, rates, currents, indices):
            array.setflags(write=False)  # results are records: shared, never edited
        self._index += n
        if n:
            self._sample = SensorSample(distance[-1], status[-1], self._index, float(times[-1]))
        return _Advance(
            self._sample, BatchResult(times, distance, status, poses, rates, currents, indices)
        )


@dataclass(frozen=True)
class _Advance:
    sample: SensorSample
    batch: BatchResult
