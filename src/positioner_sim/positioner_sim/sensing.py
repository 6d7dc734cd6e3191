"""The simulated optical sensors: exact forward model plus noise, quantization, range, faults.

Order of effects for sample ``k`` at time ``t_k``:

1. exact reading of the pose of sample ``k - latency`` (the description's ray-plane model,
   vectorized here; the initial pose stands in for samples before the first);
2. ``+ drift * t_k`` (thermal drift) ``+ noise`` (white Gaussian) ``+ spikes``;
3. quantization to the resolution (round to nearest);
4. stuck sensors hold their value from the onset of the fault (status stays OK);
5. readings outside the sensor range get status OUT_OF_RANGE (the value is kept, not
   clipped);
6. dropouts: distance NaN, status DROPOUT.

Each random effect draws from its own stream (spawned from the seed) for all six sensors every
sample, so a batch of N samples equals N single samples bit for bit.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_description import SensorStatus, Stage
from positioner_description.jit import njit
from positioner_sim.config import SimConfig
from positioner_sim.dynamics import rotation

FloatArray = npt.NDArray[np.float64]
StatusArray = npt.NDArray[np.uint8]


@njit
def _distances(
    poses: FloatArray,
    mount: FloatArray,
    beam: FloatArray,
    target: FloatArray,
    normal: FloatArray,
    out: FloatArray,
) -> None:
    rot = np.empty((3, 3))
    for n in range(poses.shape[0]):
        rotation(poses[n, 3], poses[n, 4], poses[n, 5], rot)
        for k in range(mount.shape[0]):
            numerator = 0.0
            denominator = 0.0
            for i in range(3):
                point = poses[n, i]
                direction = 0.0
                for j in range(3):
                    point += rot[i, j] * target[k, j]
                    direction += rot[i, j] * normal[k, j]
                numerator += (point - mount[k, i]) * direction
                denominator += beam[k, i] * direction
            out[n, k] = numerator / denominator


def exact_readings(stage: Stage, poses: FloatArray) -> FloatArray:
    """Noise-free readings (n, 6) for poses (n, 6): ``d = ((p + R q - s) . R n) / (m . R n)``.

    The description's ray-plane model (``positioner_description.sensor_readings``), compiled
    for many poses at once.
    """
    arrays = stage.sensor_arrays
    out = np.empty((len(poses), len(stage.sensors)))
    _distances(
        np.ascontiguousarray(poses, dtype=np.float64),
        arrays.mount_m,
        arrays.beam_dir,
        arrays.target_point_body_m,
        arrays.target_normal_body,
        out,
    )
    return out


class SensorModel:
    """Stateful measurement chain (latency buffer, stuck values, random streams)."""

    def __init__(self, stage: Stage, config: SimConfig, initial_pose: FloatArray) -> None:
        self._stage = stage
        self._config = config
        self.noise_rms_m = (
            stage.sensor_noise_rms_m if config.noise_rms_m is None else config.noise_rms_m
        )
        self.quantization_m = (
            stage.sensor_resolution_m if config.quantization_m is None else config.quantization_m
        )
        noise_seq, drop_seq, spike_seq = np.random.SeedSequence(config.seed).spawn(3)
        self._noise = np.random.default_rng(noise_seq)
        self._drop = np.random.default_rng(drop_seq)
        self._spike = np.random.default_rng(spike_seq)
        self._drift = np.array(config.sensor_drift_m_s)
        self._has_drops = any(f.kind == 'dropout' for f in config.sensor_faults)
        self._has_spikes = any(f.kind == 'spikes' for f in config.sensor_faults)
        first = exact_readings(stage, initial_pose[None, :])
        self._history = np.repeat(first, config.latency_samples, axis=0)
        self._held: dict[int, float] = {}

    def measure(self, poses: FloatArray, times: FloatArray) -> tuple[FloatArray, StatusArray]:
        """Readings and statuses (n, 6) of consecutive samples at ``poses`` (n, 6)."""
        exact = exact_readings(self._stage, poses)
        if self._config.latency_samples:
            full = np.vstack([self._history, exact])
            exact, self._history = full[: len(poses)], full[len(poses) :]
        n = len(poses)
        values = exact + times[:, None] * self._drift
        noise = self._noise.standard_normal((n, 6))
        if self.noise_rms_m > 0.0:
            values = values + self.noise_rms_m * noise
        u_drop = self._drop.random((n, 6)) if self._has_drops else np.ones((n, 6))
        if self._has_spikes:
            draws = self._spike.random((n, 6, 2))  # (hit, sign) per sensor, sample by sample
            u_spike = draws[:, :, 0]
            sign = np.where(draws[:, :, 1] < 0.5, -1.0, 1.0)
        status = np.zeros((n, 6), dtype=np.uint8)
        drop = np.zeros((n, 6), dtype=bool)
        for fault in self._config.sensor_faults:
            window = (times >= fault.start_s) & (times < fault.end_s)
            s = fault.sensor
            if fault.kind == 'spikes':
                hit = window & (u_spike[:, s] < fault.probability)
                values[hit, s] += fault.amplitude_m * sign[hit, s]
            elif fault.kind == 'dropout':
                drop[:, s] |= window & (u_drop[:, s] < fault.probability)
        if self.quantization_m > 0.0:
            values = np.round(values / self.quantization_m) * self.quantization_m
        self._apply_stuck(values, times)
        low, high = self._stage.sensor_range_m
        status[(values < low) | (values > high)] = SensorStatus.OUT_OF_RANGE
        values[drop] = np.nan
        status[drop] = SensorStatus.DROPOUT
        return values, status

    def _apply_stuck(self, values: FloatArray, times: FloatArray) -> None:
        for index, fault in enumerate(self._config.sensor_faults):
            if fault.kind != 'stuck':
                continue
            rows = np.flatnonzero((times >= fault.start_s) & (times < fault.end_s))
            if rows.size == 0:
                continue
            held = self._held.setdefault(index, float(values[rows[0], fault.sensor]))
            values[rows, fault.sensor] = held
