"""The simulated optical sensors: exact forward model plus noise, quantization, range, faults.

Order of effects for sample ``k`` at time ``t_k``:

1. exact reading of the pose of sample ``k - latency`` (the description's ray-plane model;
   the initial pose stands in for samples before the first);
2. calibration error ``(1 + gain_error) d + offset_error``, ``+ drift * t_k`` (thermal
   drift) ``+ noise`` (white Gaussian) ``+ spikes``;
3. quantization to the resolution (round to nearest, ties to even);
4. stuck sensors hold their value from the onset of the fault (status stays OK);
5. readings outside the sensor range get status OUT_OF_RANGE (the value is kept, not
   clipped);
6. dropouts: distance NaN, status DROPOUT.

Each random effect draws from its own stream (spawned from the seed) for all six sensors every
sample, so a batch of N samples equals N single samples bit for bit. The draws are taken from
the streams in blocks ahead of use (a block of N rows is the same numbers as N single rows);
the chain itself is one compiled function per sample (:func:`sample_into`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_description import SensorStatus, Stage
from positioner_runtime.jit import njit
from positioner_sim.config import SENSOR_KINDS, SensorFault, SimConfig
from positioner_sim.dynamics import rotation

FloatArray = npt.NDArray[np.float64]
StatusArray = npt.NDArray[np.uint8]
IntArray = npt.NDArray[np.int64]
KernelArgs = tuple[
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    FloatArray,
    IntArray,
    FloatArray,
    FloatArray,
    FloatArray,
]

# Layout of the settings vector.
S_NOISE, S_QUANTIZATION, S_LOW, S_HIGH, S_DRIFT, S_GAIN, S_OFFSET = 0, 1, 2, 3, 4, 10, 16
SETTINGS_SIZE = 22
# Columns of the fault table (one row per sensor fault, config order); kinds as in config.
F_KIND, F_SENSOR, F_START, F_END, F_PROBABILITY, F_AMPLITUDE = 0, 1, 2, 3, 4, 5
FAULT_COLS = 6
DROPOUT, STUCK, SPIKES = (SENSOR_KINDS.index(k) for k in ('dropout', 'stuck', 'spikes'))
OUT_OF_RANGE, LOST = int(SensorStatus.OUT_OF_RANGE), int(SensorStatus.DROPOUT)
DRAW_ROWS = 256
"""Samples of random draws taken from the streams at a time."""


@njit
def reading_into(pose: FloatArray, optics: FloatArray, rot: FloatArray, out: FloatArray) -> None:
    """Noise-free readings (6,) of one pose: ``d = ((p + R q - s) . R n) / (m . R n)``.

    ``optics`` (4, 6, 3) stacks the sensors' mount points ``s``, beam directions ``m``, body
    target points ``q`` and body target normals ``n``; scratch ``rot`` (3, 3).
    """
    rotation(pose[3], pose[4], pose[5], rot)
    for k in range(optics.shape[1]):
        numerator = 0.0
        denominator = 0.0
        for i in range(3):
            point = pose[i]
            direction = 0.0
            for j in range(3):
                point += rot[i, j] * optics[2, k, j]
                direction += rot[i, j] * optics[3, k, j]
            numerator += (point - optics[0, k, i]) * direction
            denominator += optics[1, k, i] * direction
        out[k] = numerator / denominator


@njit
def _readings(poses: FloatArray, optics: FloatArray, out: FloatArray) -> None:
    rot = np.empty((3, 3))
    for n in range(poses.shape[0]):
        reading_into(poses[n], optics, rot, out[n])


def optics_array(stage: Stage) -> FloatArray:
    """The stage's sensor geometry stacked for the kernels, shape (4, 6, 3)."""
    arrays = stage.sensor_arrays
    return np.ascontiguousarray(
        np.stack(
            [
                arrays.mount_m,
                arrays.beam_dir,
                arrays.target_point_body_m,
                arrays.target_normal_body,
            ]
        ),
        dtype=np.float64,
    )


def exact_readings(stage: Stage, poses: FloatArray) -> FloatArray:
    """Noise-free readings (n, 6) for poses (n, 6): ``d = ((p + R q - s) . R n) / (m . R n)``.

    The description's ray-plane model (``positioner_description.sensor_readings``), compiled
    for many poses at once.
    """
    out = np.empty((len(poses), len(stage.sensors)))
    _readings(np.ascontiguousarray(poses, dtype=np.float64), optics_array(stage), out)
    return out


@njit
def sample_into(
    pose: FloatArray,
    t: float,
    row: int,
    optics: FloatArray,
    settings: FloatArray,
    faults: FloatArray,
    held: FloatArray,
    ring: FloatArray,
    counters: IntArray,
    noise: FloatArray,
    drops: FloatArray,
    spikes: FloatArray,
    rot: FloatArray,
    exact: FloatArray,
    values: FloatArray,
    status: StatusArray,
) -> None:
    """One sample of the chain (module docstring) at ``pose``, time ``t``, into ``values``.

    ``row`` is the sample's row of the draws ``noise`` (., 6), ``drops`` (., 6), ``spikes``
    (., 6, 2) (hit, sign). State: ``held`` (faults, 2) = (set, value) of each stuck fault,
    ``ring`` (latency, 6) the readings in flight with ``counters[0]`` its head. Scratch:
    ``rot`` (3, 3), ``exact`` (6,).
    """
    reading_into(pose, optics, rot, exact)
    latency = ring.shape[0]
    if latency:
        head = counters[0]
        for k in range(6):
            late = ring[head, k]
            ring[head, k] = exact[k]
            exact[k] = late
        counters[0] = (head + 1) % latency
    for k in range(6):
        gain = 1.0 + settings[S_GAIN + k]
        values[k] = gain * exact[k] + settings[S_OFFSET + k] + t * settings[S_DRIFT + k]
        status[k] = 0
    if settings[S_NOISE] > 0.0:
        for k in range(6):
            values[k] = values[k] + settings[S_NOISE] * noise[row, k]
    dropped = 0
    for f in range(faults.shape[0]):
        s = int(faults[f, F_SENSOR])
        kind = int(faults[f, F_KIND])
        if not (faults[f, F_START] <= t < faults[f, F_END]):
            continue
        if kind == SPIKES and spikes[row, s, 0] < faults[f, F_PROBABILITY]:
            sign = -1.0 if spikes[row, s, 1] < 0.5 else 1.0
            values[s] += faults[f, F_AMPLITUDE] * sign
        elif kind == DROPOUT and drops[row, s] < faults[f, F_PROBABILITY]:
            dropped |= 1 << s
    step = settings[S_QUANTIZATION]
    if step > 0.0:
        for k in range(6):
            values[k] = np.rint(values[k] / step) * step
    for f in range(faults.shape[0]):
        s = int(faults[f, F_SENSOR])
        if int(faults[f, F_KIND]) == STUCK and faults[f, F_START] <= t < faults[f, F_END]:
            if held[f, 0] == 0.0:
                held[f, 0], held[f, 1] = 1.0, values[s]
            values[s] = held[f, 1]
    for k in range(6):
        if values[k] < settings[S_LOW] or values[k] > settings[S_HIGH]:
            status[k] = OUT_OF_RANGE
        if dropped & (1 << k):
            values[k] = np.nan
            status[k] = LOST


@njit
def _measure(
    poses: FloatArray,
    first_index: int,
    dt: float,
    row: int,
    optics: FloatArray,
    settings: FloatArray,
    faults: FloatArray,
    held: FloatArray,
    ring: FloatArray,
    counters: IntArray,
    noise: FloatArray,
    drops: FloatArray,
    spikes: FloatArray,
    values: FloatArray,
    status: StatusArray,
) -> None:
    rot, exact = np.empty((3, 3)), np.empty(6)
    for j in range(poses.shape[0]):
        t = (first_index + j) * dt
        sample_into(
            poses[j],
            t,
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
            values[j],
            status[j],
        )


def fault_table(faults: tuple[SensorFault, ...]) -> FloatArray:
    """Pack the sensor faults for the kernels, one row each (F_* columns)."""
    table = np.zeros((len(faults), FAULT_COLS))
    for row, f in enumerate(faults):
        kind = SENSOR_KINDS.index(f.kind)
        table[row] = (kind, f.sensor, f.start_s, f.end_s, f.probability, f.amplitude_m)
    return table


class SensorModel:
    """Stateful measurement chain (latency ring, stuck values, random streams and their draws).

    ``kernel_args`` are the arrays :func:`sample_into` takes after ``row``; :meth:`reserve`
    hands out rows of the draws.
    """

    def __init__(self, stage: Stage, config: SimConfig, initial_pose: FloatArray) -> None:
        self.noise_rms_m = (
            stage.sensor_noise_rms_m if config.noise_rms_m is None else config.noise_rms_m
        )
        self.quantization_m = (
            stage.sensor_resolution_m if config.quantization_m is None else config.quantization_m
        )
        self.period_s = config.period_s
        low, high = stage.sensor_range_m
        self.optics = optics_array(stage)
        self.settings = np.array(
            [
                self.noise_rms_m,
                self.quantization_m,
                low,
                high,
                *config.sensor_drift_m_s,
                *config.sensor_gain_error,
                *config.sensor_offset_error_m,
            ]
        )
        self.faults = fault_table(config.sensor_faults)
        self.held = np.zeros((len(config.sensor_faults), 2))
        first = exact_readings(stage, initial_pose[None, :])
        self.ring = np.ascontiguousarray(np.repeat(first, config.latency_samples, axis=0))
        self.counters = np.zeros(1, dtype=np.int64)
        noise_seq, drop_seq, spike_seq = np.random.SeedSequence(config.seed).spawn(3)
        self._noise = np.random.default_rng(noise_seq)
        self._drop = np.random.default_rng(drop_seq)
        self._spike = np.random.default_rng(spike_seq)
        self._has_drops = any(f.kind == 'dropout' for f in config.sensor_faults)
        self._has_spikes = any(f.kind == 'spikes' for f in config.sensor_faults)
        self._rows = self._row = 0  # buffered samples of draws, first unused
        self.noise = np.empty((0, 6))
        self.drops = np.empty((0, 6))
        self.spikes = np.empty((0, 6, 2))
        self.kernel_args = self._kernel_args()

    def _kernel_args(self) -> KernelArgs:
        return (
            self.optics,
            self.settings,
            self.faults,
            self.held,
            self.ring,
            self.counters,
            self.noise,
            self.drops,
            self.spikes,
        )

    def reserve(self, n: int) -> int:
        """Row of the first of the next ``n`` samples' draws (refilled as needed).

        A refill may replace the buffers: take ``kernel_args`` after this call.
        """
        row = self._row
        if row + n > self._rows:
            self._refill(n)
            row = 0
        self._row = row + n
        return row

    def unreserve(self, n: int) -> None:
        """Give back the last ``n`` reserved rows (their samples were not taken)."""
        self._row -= n

    def _refill(self, n: int) -> None:
        """Move the unused draws to the top and draw the rest: ``max(n, DRAW_ROWS)`` rows."""
        rows, first = max(n, DRAW_ROWS), self._row
        left = self._rows - first
        for name, active, draw in (
            ('noise', True, self._noise.standard_normal),
            ('drops', self._has_drops, self._drop.random),
            ('spikes', self._has_spikes, self._spike.random),
        ):
            if active:
                old = getattr(self, name)
                new = old if len(old) == rows else np.empty((rows, *old.shape[1:]))
                new[:left] = old[first:]
                draw(out=new[left:])
                setattr(self, name, new)
        self._rows, self._row = rows, 0
        self.kernel_args = self._kernel_args()

    def measure(self, poses: FloatArray, first_index: int) -> tuple[FloatArray, StatusArray]:
        """Readings and statuses (n, 6) of samples ``first_index ..`` at ``poses`` (n, 6)."""
        n = len(poses)
        values, status = np.empty((n, 6)), np.empty((n, 6), dtype=np.uint8)
        row = self.reserve(n)
        _measure(
            np.ascontiguousarray(poses, dtype=np.float64),
            first_index,
            self.period_s,
            row,
            *self.kernel_args,
            values,
            status,
        )
        return values, status
