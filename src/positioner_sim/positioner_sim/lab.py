"""The lab plant: actuation delay, floor vibration, actuator noise and thermal drift.

What each effect is, its value in the ``lab`` profile and why: docs/stage.md, "The lab plant".

* **Actuation delay** ``d = m T + f T`` (``T`` the period, ``m`` whole periods, ``0 <= f < 1``):
  the command computed from sample ``k`` acts from ``t_k + d`` on. Over ``[t_k, t_k+1)`` the
  amplifiers therefore hold the command of sample ``k - m - 1`` until ``t_k + f T`` and that of
  sample ``k - m`` after it; before the first command they hold the start currents (a DAQ
  output keeps its last value). The period is integrated as those two pieces
  (:func:`actuate`).
* **Floor vibration**: the stator stands on a floor whose velocity has, in every
  one-third-octave band of the criterion, the same RMS (a VC curve). The plant's state is
  relative to the stator, which accelerates with ``a_b``: the platen feels ``-c M a_b`` at its
  centre of mass (:func:`positioner_sim.dynamics.vibration_into`), ``c`` the profile's
  ``floor_coupling`` (1 without the fluid; the fluid moving with the stator carries the platen
  along with all but a few percent of ``a_b``, docs/stage.md). ``a_b`` is synthesised
  (:class:`FloorVibration`) block by block from the seed by inverse FFT of the target spectrum
  with random Gaussian coefficients, the blocks overlapped by half with a sine window (the
  squares of the two windows add up to one, so the sum is stationary with the target PSD).
  Every sample depends on its grid index and the seed only: a batch and single steps see the
  same bits.
* **Actuator noise**: per period and coil, white current noise on the amplifier's input
  (``current_noise_rms_a``), so it shows in the applied currents after the amplifier's lag;
  force ripple as a random factor ``1 + r`` on the coil's force (``force_ripple_fraction``
  RMS), which the current does not show.
* **Thermal drift**: every coil's k_u and the fluid's viscous damping (linear and rotational;
  the quadratic drag is inertial and stays) scaled by ``1 + A (1 - exp(-t / tau))``, taken at
  the middle of each period.
* **Plant schedule** (:mod:`positioner_sim.schedule`, ``SimConfig.plant_changes``): the
  mass and inertias, every coil's k_u and the viscous damping scaled by the product of the
  changes' factors, taken at the middle of each period too (on top of the thermal drift).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from positioner_runtime.jit import njit
from positioner_sim import dynamics as dyn
from positioner_sim.config import SimConfig
from positioner_sim.schedule import schedule_table

FloatArray = npt.NDArray[np.float64]

VIBRATION_SAMPLES_PER_PERIOD = 2
"""Floor acceleration samples per sample period (2 kHz at 1 kHz: content <= 90 Hz)."""
VIBRATION_BLOCK = 2**16
"""Grid samples of one synthesis block (33 s at 2 kHz; 0.03 Hz between spectral lines)."""
ACTUATOR_STREAM, VIBRATION_STREAM = 3, 4
"""Spawn keys of the lab's random streams (0..2 are the sensors')."""
DRAW_ROWS = 256
"""Periods of actuator draws and vibration samples prepared at a time."""
THIRD_OCTAVE_WIDTH = 2.0 ** (1.0 / 6.0) - 2.0 ** (-1.0 / 6.0)
"""Bandwidth of a one-third-octave band over its centre frequency (0.2316)."""


def third_octave_centres(first_hz: float, last_hz: float) -> FloatArray:
    """Centres ``first * 2^(k/3)`` of the one-third-octave bands from ``first`` to ``last``."""
    count = int(round(3.0 * math.log2(last_hz / first_hz))) + 1
    return np.asarray(first_hz * 2.0 ** (np.arange(count) / 3.0), dtype=np.float64)


def floor_acceleration_psd(
    frequency_hz: npt.ArrayLike, velocity_rms_m_s: float, band_hz: tuple[float, float]
) -> FloatArray:
    """One-sided PSD of the floor acceleration [(m/s^2)^2/Hz] of a VC-type criterion.

    Velocity RMS ``v`` in every one-third-octave band between the centres ``band_hz``: the
    velocity PSD is ``v^2 / (0.2316 f)`` from the lower edge of the first band to the upper
    edge of the last (zero outside), the acceleration PSD ``(2 pi f)^2`` times that.
    """
    f = np.asarray(frequency_hz, dtype=np.float64)
    centres = third_octave_centres(*band_hz)
    low, high = centres[0] * 2.0 ** (-1.0 / 6.0), centres[-1] * 2.0 ** (1.0 / 6.0)
    inside = (f >= low) & (f <= high) & (f > 0.0)
    safe = np.where(inside, f, 1.0)
    psd = (2.0 * np.pi * safe) ** 2 * velocity_rms_m_s**2 / (THIRD_OCTAVE_WIDTH * safe)
    return np.asarray(np.where(inside, psd, 0.0), dtype=np.float64)


class FloorVibration:
    """The floor's base acceleration ``a_b`` (x, y, z) [m/s^2] at grid times ``g / rate``."""

    def __init__(
        self, seed: int, velocity_rms_m_s: float, band_hz: tuple[float, float], rate_hz: float
    ) -> None:
        self.seed = seed
        self.rate_hz = rate_hz
        length = VIBRATION_BLOCK
        frequencies = np.fft.rfftfreq(length, 1.0 / rate_hz)
        psd = floor_acceleration_psd(frequencies, velocity_rms_m_s, band_hz)
        # a line of irfft variance (2 / L^2) E|X|^2 = S df, E|X|^2 = 2 A^2 for X = A (a + i b)
        self._amplitude = np.sqrt(psd * rate_hz * length / 4.0)
        self._window = np.sin(np.pi * (np.arange(length) + 0.5) / length)
        self._blocks: dict[int, FloatArray] = {}

    def _block(self, index: int) -> FloatArray:
        """Windowed block ``index`` (>= 0), shape (L, 3); the last three are kept."""
        block = self._blocks.get(index)
        if block is None:
            sequence = np.random.SeedSequence(self.seed, spawn_key=(VIBRATION_STREAM, index))
            draws = np.random.default_rng(sequence).standard_normal((3, len(self._amplitude), 2))
            spectrum = self._amplitude * (draws[..., 0] + 1j * draws[..., 1])
            block = np.fft.irfft(spectrum, n=VIBRATION_BLOCK, axis=-1).T * self._window[:, None]
            if len(self._blocks) >= 3:
                del self._blocks[min(self._blocks)]
            self._blocks[index] = block
        return block

    def samples(self, first: int, end: int) -> FloatArray:
        """``a_b`` at the grid indices ``first .. end - 1`` (``first >= -L / 2``), (n, 3)."""
        hop = VIBRATION_BLOCK // 2
        out = np.zeros((end - first, 3))
        shifted = np.arange(first, end) + hop  # block b covers shifted [b hop, b hop + L)
        for index in range(int(shifted[0]) // hop - 1, int(shifted[-1]) // hop + 1):
            if index < 0:
                continue
            offset = shifted - index * hop
            mine = (offset >= 0) & (offset < VIBRATION_BLOCK)
            if np.any(mine):
                out[mine] += self._block(index)[offset[mine]]
        return out


class LabModel:
    """The lab plant's state over one run from sample 0, in one buffer for the kernel.

    The buffer (:attr:`buffer`, float64) is the settings and counters head (``E_*`` of
    :mod:`positioner_sim.dynamics`), then the command queue (rows, coils), the actuator draws
    (rows, 16: current noise, force ripple) and the vibration samples (rows, 3) of the periods
    :meth:`reserve` prepared, then the plant schedule (rows, 4, :func:`schedule_table`): one
    kernel argument instead of seven. ``inertia`` is the start-of-run (mass [kg], Ixx, Iyy,
    Izz [kg m^2]) that the schedule scales.
    """

    def __init__(self, config: SimConfig, start_currents: FloatArray, inertia: FloatArray) -> None:
        lab = config.lab
        self.profile = lab
        whole = math.floor(lab.actuation_delay_periods)
        head = np.zeros(dyn.ENV_SIZE)
        head[dyn.E_DELAY_PERIODS] = whole
        head[dyn.E_DELAY_FRACTION] = lab.actuation_delay_periods - whole
        head[dyn.E_CURRENT_NOISE] = lab.current_noise_rms_a
        head[dyn.E_RIPPLE] = lab.force_ripple_fraction
        head[dyn.E_KU_DRIFT] = lab.k_u_drift_fraction
        head[dyn.E_DAMP_DRIFT] = lab.damping_drift_fraction
        head[dyn.E_DRIFT_TAU] = lab.drift_time_constant_s
        head[dyn.E_VIB_RATE] = VIBRATION_SAMPLES_PER_PERIOD * config.rate_hz
        queue_rows = whole + 2 if lab.actuation_delay_periods > 0.0 else 0
        head[dyn.E_QUEUE_ROWS] = queue_rows
        head[dyn.E_BASE_MASS : dyn.E_BASE_MASS + 4] = inertia
        self.schedule = schedule_table(config.plant_changes)
        head[dyn.E_SCHEDULE_ROWS] = len(self.schedule)
        self.coils = len(start_currents)
        queue = np.repeat(np.asarray(start_currents, dtype=np.float64)[None, :], queue_rows, 0)
        self.vibration = (
            FloorVibration(
                config.seed, lab.floor_velocity_rms_m_s, lab.floor_band_hz, head[dyn.E_VIB_RATE]
            )
            if lab.floor_velocity_rms_m_s > 0.0
            else None
        )
        noisy = lab.current_noise_rms_a > 0.0 or lab.force_ripple_fraction > 0.0
        self._stream = (
            np.random.default_rng(
                np.random.SeedSequence(config.seed, spawn_key=(ACTUATOR_STREAM,))
            )
            if noisy
            else None
        )
        self.end = 0
        """Periods prepared: ``buffer[E_FIRST_PERIOD] .. end - 1``."""
        self.buffer = self._pack(head, queue, np.zeros((0, 16)), np.zeros((0, 3)))

    def _pack(
        self, head: FloatArray, queue: FloatArray, draws: FloatArray, vib: FloatArray
    ) -> FloatArray:
        head[dyn.E_DRAW_ROWS], head[dyn.E_VIB_ROWS] = len(draws), len(vib)
        parts = [head, queue.ravel(), draws.ravel(), vib.ravel(), self.schedule.ravel()]
        return np.concatenate(parts)

    def _views(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        return (self.buffer[: dyn.ENV_SIZE], *views(self.buffer, self.coils)[:3])

    def reserve(self, first_index: int, n: int) -> None:
        """Prepare periods ``first_index .. first_index + n - 1`` (they come in order)."""
        if first_index + n > self.end:
            self._refill(first_index, n)

    def _refill(self, first: int, n: int) -> None:
        end = first + max(n, DRAW_ROWS)
        head, queue, draws, vib = (v.copy() for v in self._views())
        if self._stream is not None:
            new = np.empty((end - first, 16))
            kept = draws[first - int(head[dyn.E_FIRST_PERIOD]) :]
            new[: len(kept)] = kept
            self._stream.standard_normal(out=new[len(kept) :])
            draws = new
        if self.vibration is not None:
            grid_first = first * VIBRATION_SAMPLES_PER_PERIOD - 1
            grid_end = end * VIBRATION_SAMPLES_PER_PERIOD + 2
            vib = self.profile.floor_coupling * self.vibration.samples(grid_first, grid_end)
            head[dyn.E_VIB_FIRST] = grid_first
        head[dyn.E_FIRST_PERIOD] = first
        self.end = end
        self.buffer = self._pack(head, queue, draws, vib)


@njit
def views(env: FloatArray, coils: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The command queue (rows, coils), draws (rows, 16), vibration (rows, 3) and plant
    schedule (rows, 4) in ``env``."""
    queue_rows = int(env[dyn.E_QUEUE_ROWS])
    draw_rows, vib_rows = int(env[dyn.E_DRAW_ROWS]), int(env[dyn.E_VIB_ROWS])
    schedule_rows = int(env[dyn.E_SCHEDULE_ROWS])
    at = dyn.ENV_SIZE
    queue = env[at : at + queue_rows * coils].reshape((queue_rows, coils))
    at += queue_rows * coils
    draws = env[at : at + draw_rows * 16].reshape((draw_rows, 16))
    at += draw_rows * 16
    vib = env[at : at + vib_rows * 3].reshape((vib_rows, 3))
    at += vib_rows * 3
    schedule = env[at : at + schedule_rows * dyn.SCHEDULE_COLS]
    return queue, draws, vib, schedule.reshape((schedule_rows, dyn.SCHEDULE_COLS))


@njit
def _drift(amplitude: float, t: float, tau: float) -> float:
    return 1.0 + amplitude * (1.0 - math.exp(-t / tau))


@njit
def _scheduled(schedule: FloatArray, code: int, t: float) -> float:
    """Product of the factors of the changes of parameter ``code`` at ``t`` (schedule.py)."""
    result = 1.0
    for k in range(schedule.shape[0]):
        if int(schedule[k, dyn.C_PARAMETER]) != code or t < schedule[k, dyn.C_START]:
            continue
        factor, ramp = schedule[k, dyn.C_FACTOR], schedule[k, dyn.C_RAMP]
        start = schedule[k, dyn.C_START]
        if ramp > 0.0 and t < start + ramp:
            result *= 1.0 + (factor - 1.0) * ((t - start) / ramp)
        else:
            result *= factor
    return result


@njit
def _apply_schedule(
    schedule: FloatArray, env: FloatArray, t: float, par: FloatArray, gain: FloatArray
) -> None:
    """Scale the mass and inertias, the viscous damping and the coil gains at ``t``."""
    mass = _scheduled(schedule, dyn.SCHEDULE_MASS, t)
    for r in range(4):
        par[dyn.P_MASS + r] = env[dyn.E_BASE_MASS + r] * mass
    par[dyn.P_DAMP_SCALE] *= _scheduled(schedule, dyn.SCHEDULE_VISCOUS_DAMPING, t)
    k_u = _scheduled(schedule, dyn.SCHEDULE_K_U, t)
    for c in range(gain.shape[0]):
        gain[c] *= k_u


@njit
def actuate(
    command: FloatArray,
    index: int,
    dt: float,
    env: FloatArray,
    queue: FloatArray,
    draws: FloatArray,
    vib: FloatArray,
    schedule: FloatArray,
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
    work: FloatArray,
    rot: FloatArray,
    held: FloatArray,
    gain: FloatArray,
    cmd: FloatArray,
    mean: FloatArray,
) -> None:
    """Period ``index`` (from ``index dt``) for the (limited) ``command`` of its sample.

    Delays the command (module docstring), adds the current noise and sets the force factors
    and the damping drift from the period's draws, then integrates
    (:func:`positioner_sim.dynamics.period`), in two pieces when the delay has a fraction of a
    period. ``env`` is :attr:`LabModel.buffer`, ``queue``, ``draws``, ``vib``, ``schedule``
    its :func:`views`. The ideal plant (no queue, no draws, no drift, no schedule)
    integrates ``command`` as it is. Scratch: ``held``, ``gain``, ``cmd``, ``mean`` (coils,).
    """
    coils = command.shape[0]
    t0 = index * dt
    queue_rows, draw_rows = queue.shape[0], draws.shape[0]
    row = index - int(env[dyn.E_FIRST_PERIOD])
    late, early = command, command
    if queue_rows:
        head = int(env[dyn.E_QUEUE_HEAD])
        whole = int(env[dyn.E_DELAY_PERIODS])
        queue[head, :] = command
        late = queue[(head - whole + queue_rows) % queue_rows]
        early = queue[(head - whole - 1 + 2 * queue_rows) % queue_rows]
        env[dyn.E_QUEUE_HEAD] = (head + 1) % queue_rows
    for c in range(coils):
        gain[c] = 1.0
    if env[dyn.E_KU_DRIFT] != 0.0:
        factor = _drift(env[dyn.E_KU_DRIFT], t0 + 0.5 * dt, env[dyn.E_DRIFT_TAU])
        for c in range(coils):
            gain[c] = factor
    if env[dyn.E_DAMP_DRIFT] != 0.0:
        par[dyn.P_DAMP_SCALE] = _drift(env[dyn.E_DAMP_DRIFT], t0 + 0.5 * dt, env[dyn.E_DRIFT_TAU])
    if schedule.shape[0]:
        if env[dyn.E_DAMP_DRIFT] == 0.0:
            par[dyn.P_DAMP_SCALE] = 1.0
        _apply_schedule(schedule, env, t0 + 0.5 * dt, par, gain)
    noisy = draw_rows > 0
    if noisy:
        for c in range(coils):
            gain[c] *= 1.0 + env[dyn.E_RIPPLE] * draws[row, coils + c]
    fraction = env[dyn.E_DELAY_FRACTION]
    pieces = 2 if fraction > 0.0 else 1
    for piece in range(pieces):
        source = late if piece == pieces - 1 else early
        for c in range(coils):
            held[c] = source[c] + env[dyn.E_CURRENT_NOISE] * draws[row, c] if noisy else source[c]
        start, length, n, n_contact = t0, dt, substeps, contact_substeps
        if pieces == 2:
            share = fraction if piece == 0 else 1.0 - fraction
            start = t0 if piece == 0 else t0 + fraction * dt
            length = fraction * dt if piece == 0 else dt - fraction * dt
            n = max(1, int(round(substeps * share)))
            n_contact = max(n, int(round(contact_substeps * share)))
        dyn.period(
            s,
            cur,
            held,
            start,
            length,
            tau,
            n,
            n_contact,
            fault_after,
            act,
            cyl,
            pads,
            par,
            dist,
            vib,
            env,
            gain,
            work,
            rot,
            cmd,
            mean,
        )
