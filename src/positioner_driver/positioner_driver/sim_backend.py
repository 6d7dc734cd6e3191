"""The ``sim`` backend: a voltage-level simulated DAQ around the plant simulator.

It behaves like the lab's DAQ card plus amplifiers plus sensors, so the whole driver path
(calibration, limits, watchdog) runs in CI exactly as on the lab PC:

* AO: the written voltages are quantized by a ``dac_bits`` DAC, clipped to the AO range and
  held (zero-order hold); the amplifiers turn them into currents through the *inverse* amplifier
  calibration, and the plant integrates them for one period per tick.
* AI: each sensor distance becomes a voltage through the *inverse* sensor calibration, then a
  ``adc_bits`` ADC. A reading the sensor cannot produce (the simulator's dropout, NaN) drives
  the output to the upper AI rail, like an optical sensor that lost its target.
* Clock: ``realtime=True`` waits on a drift-free software schedule; ticks missed by a late
  caller still advance the plant (the AO holds its value meanwhile) and appear as index gaps.
  ``realtime=False`` is lockstep: every wait returns at once and advances exactly one period.
* Faults (:class:`SimDaqFault`): ``stuck`` freezes a sensor's voltage, ``out_of_range`` drives
  it to the rail, ``raise`` makes a read raise :class:`DaqError` (once, or on every read with
  ``repeat``), ``open`` makes :meth:`open` fail. Simulator faults (dropouts, coil faults,
  disturbances) come through ``options['sim_config']``.
* Current read-back: :meth:`read_currents` gives the simulator's coil currents of the period
  that just ended (``DaqCapabilities.current_readback``), for the driver's open-coil test.
* Actuation delay: the driver's read -> write already applies each command one tick after the
  sample it came from, so the plant gets ``actuation_delay_s = 0`` unless ``sim_config`` sets it
  (the other effects of its plant profile stay).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from positioner_driver.clock import SoftwareSampleClock
from positioner_driver.daq import DaqCapabilities, DaqConfig, FloatArray, SampleTick, quantize
from positioner_driver.errors import BackendUnavailableError, ConfigError, DaqError

if TYPE_CHECKING:
    from positioner_sim import SensorSample, SimConfig, Simulator

FAULT_KINDS = ('stuck', 'out_of_range', 'raise', 'open')


@dataclass(frozen=True)
class SimDaqFault:
    """A fault of the simulated DAQ from simulated time ``start_s`` on (sensor index 0..5)."""

    kind: str
    sensor: int = 0
    start_s: float = 0.0
    repeat: bool = False

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ConfigError(f'sim fault kind must be one of {FAULT_KINDS}, got {self.kind!r}')
        if not (isinstance(self.sensor, int) and 0 <= self.sensor < 6):
            raise ConfigError(f'sim fault sensor must be 0..5, got {self.sensor!r}')
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ConfigError(f'sim fault start_s must be >= 0, got {self.start_s}')


@dataclass(frozen=True)
class SimDaqOptions:
    """Options of the simulated DAQ (``DaqConfig.options`` keys of the same names)."""

    realtime: bool = True
    adc_bits: int = 16
    dac_bits: int = 16
    seed: int = 0
    max_catch_up_ticks: int = 50
    faults: tuple[SimDaqFault, ...] = ()
    coil_faults: tuple[tuple[int, float, str], ...] = ()
    """(coil 0..7, failure time [s], 'open' | 'short') added to the simulator's coil faults
    (``positioner_sim.CoilFault``); a pair is an open coil."""

    def __post_init__(self) -> None:
        for name in ('adc_bits', 'dac_bits'):
            bits = getattr(self, name)
            if not (isinstance(bits, int) and 0 <= bits <= 32):
                raise ConfigError(f'sim {name} must be an int in 0..32 (0 = ideal), got {bits!r}')
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ConfigError(f'sim seed must be a non-negative int, got {self.seed!r}')
        if not 0 <= self.max_catch_up_ticks <= 10000:
            raise ConfigError('sim max_catch_up_ticks must be in 0..10000')

    @classmethod
    def from_mapping(cls, options: Mapping[str, Any]) -> SimDaqOptions:
        """Build from ``DaqConfig.options`` (unknown keys other than ``sim_config`` rejected)."""
        known = {
            'realtime',
            'adc_bits',
            'dac_bits',
            'seed',
            'max_catch_up_ticks',
            'faults',
            'coil_faults',
            'sim_config',
        }
        unknown = set(options) - known
        if unknown:
            raise ConfigError(
                f'sim backend: unknown options {sorted(unknown)}; known {sorted(known)}'
            )
        faults = tuple(
            f if isinstance(f, SimDaqFault) else SimDaqFault(**f)
            for f in options.get('faults', ())
        )
        coil_faults = tuple(
            (int(fault[0]), float(fault[1]), str(fault[2]) if len(fault) > 2 else 'open')
            for fault in options.get('coil_faults', ())
        )
        kwargs = {
            k: v for k, v in options.items() if k not in ('faults', 'coil_faults', 'sim_config')
        }
        return cls(faults=faults, coil_faults=coil_faults, **kwargs)


class SimDaqBackend:
    """Simulated DAQ (see the module docstring). Ground truth: :attr:`simulator`."""

    def __init__(
        self, config: DaqConfig, options: SimDaqOptions, sim_config: SimConfig | None = None
    ) -> None:
        self.config = config
        self.options = options
        self._sim_config = sim_config
        self.simulator: Simulator | None = None
        self._clock = SoftwareSampleClock(config.period_s)
        cal = config.calibration
        self._zero = quantize(
            cal.amps_to_volts(np.zeros(8)), cal.coil_voltage_range_v, options.dac_bits
        )
        self._held = self._zero.copy()
        self._sample: SensorSample | None = None
        self._frozen: dict[int, float] = {}
        self._raised: set[int] = set()
        self._open = False

    # -- DaqBackend --------------------------------------------------------------------------
    def open(self) -> DaqCapabilities:
        """Create the simulator (platen at rest, outputs at 0 A) and start the clock."""
        for fault in self.options.faults:
            if fault.kind == 'open':
                raise DaqError('simulated DAQ: open failed (injected fault "open")')
        try:
            from positioner_sim import CoilFault, SimConfig, Simulator
        except ImportError as error:
            raise BackendUnavailableError(
                'the sim backend needs the positioner_sim package (build the workspace and '
                f'`source ros2_ws/activate`): {error}'
            ) from error
        sim_config = self._sim_config or SimConfig(
            rate_hz=self.config.rate_hz, seed=self.options.seed
        )
        if self.options.coil_faults:
            opened = tuple(CoilFault(c, t, kind) for c, t, kind in self.options.coil_faults)
            sim_config = replace(sim_config, coil_faults=sim_config.coil_faults + opened)
        if sim_config.actuation_delay_s is None:
            # the plant profile's actuation delay models a DAQ's read-compute-write; here the
            # driver's own read -> write already applies each command one tick later, so the
            # plant adds none on top (the rest of the profile stays; an explicit value wins)
            sim_config = replace(sim_config, actuation_delay_s=0.0)
        if not math.isclose(sim_config.rate_hz, self.config.rate_hz):
            raise ConfigError(
                f'sim_config.rate_hz {sim_config.rate_hz} differs from the '
                f'driver rate {self.config.rate_hz}'
            )
        self.simulator = Simulator(self.config.stage, sim_config)
        self._sample = self.simulator.sample()
        self._held = self._zero.copy()
        self._frozen.clear()
        self._raised.clear()
        if self.options.realtime:
            self._clock.start()
        self._open = True
        return self.capabilities

    @property
    def capabilities(self) -> DaqCapabilities:
        """Capabilities of the simulated card."""
        cal = self.config.calibration
        mode = 'software-timed real time' if self.options.realtime else 'lockstep'
        return DaqCapabilities(
            backend='sim',
            hardware_timed=False,
            ai_range_v=cal.sensor_voltage_range_v,
            ao_range_v=cal.coil_voltage_range_v,
            ai_resolution_bits=self.options.adc_bits,
            ao_resolution_bits=self.options.dac_bits,
            rate_hz=self.config.rate_hz,
            description=f'simulated DAQ around positioner_sim ({mode})',
            current_readback=True,
        )

    def close(self) -> None:
        """Outputs to zero current; further reads fail (the simulator stays for inspection)."""
        self._held = self._zero.copy()
        self._open = False

    def wait_for_sample(self) -> SampleTick:
        """Advance the plant to the next tick with the held currents (see the module doc)."""
        sim = self._require_open()
        if self.options.realtime:
            tick = self._clock.wait()
            steps = 1 + min(tick.missed, self.options.max_catch_up_ticks)
            lateness, late, missed = tick.lateness_s, tick.late, tick.missed
        else:
            steps, lateness, late, missed = 1, 0.0, False, 0
        currents = self.config.calibration.volts_to_amps(self._held)
        if steps == 1:
            self._sample = sim.step(currents)
        else:
            sim.run(np.tile(currents, (steps, 1)))
            self._sample = sim.sample()
        return SampleTick(
            index=self._sample.sample_index,
            time_s=self._sample.time_s,
            lateness_s=lateness,
            late=late,
            missed=missed,
        )

    def read_sensors(self) -> FloatArray:
        """The six sensor voltages of the current tick [V] (faults applied)."""
        self._require_open()
        assert self._sample is not None
        sample = self._sample
        cal = self.config.calibration
        rail = cal.sensor_voltage_range_v[1]
        distance = np.where(sample.status == 0, sample.distance, np.nan)
        distance = np.where(np.isfinite(sample.distance), distance, np.nan)
        # the simulator flags OUT_OF_RANGE but keeps the number: the sensor still outputs it
        distance = np.where(sample.status == 1, sample.distance, distance)
        volts = cal.metres_to_volts(distance)
        volts = np.where(np.isfinite(volts), volts, rail)
        for k, fault in enumerate(self.options.faults):
            if sample.time_s < fault.start_s:
                continue
            if fault.kind == 'raise' and (fault.repeat or k not in self._raised):
                self._raised.add(k)
                raise DaqError(
                    f'simulated DAQ: read failed at t = {sample.time_s:.4f} s '
                    '(injected fault "raise")'
                )
            if fault.kind == 'stuck':
                volts[fault.sensor] = self._frozen.setdefault(k, float(volts[fault.sensor]))
            elif fault.kind == 'out_of_range':
                volts[fault.sensor] = rail
        return quantize(volts, cal.sensor_voltage_range_v, self.options.adc_bits)

    def read_currents(self) -> FloatArray:
        """The coil currents of the period that just ended [A], as a shunt read-back gives them:
        the amplifiers' outputs in the simulator (an open coil carries 0 A)."""
        return self._require_open().applied_currents

    def write_coils(self, volts: FloatArray) -> None:
        """Latch eight AO voltages [V] (DAC-quantized, clipped); held until the next write."""
        self._require_open()
        v = np.asarray(volts, dtype=np.float64)
        if v.shape != (8,) or not np.all(np.isfinite(v)):
            raise DaqError(f'simulated DAQ: write needs 8 finite voltages, got {v!r}')
        self._held = quantize(
            v, self.config.calibration.coil_voltage_range_v, self.options.dac_bits
        )

    def zero_volts(self) -> FloatArray:
        """AO voltages that command 0 A [V]."""
        return self._zero.copy()

    # -- ground truth ------------------------------------------------------------------------
    @property
    def held_volts(self) -> FloatArray:
        """The AO voltages currently held [V]."""
        return self._held.copy()

    def true_state(self) -> tuple[float, FloatArray, FloatArray]:
        """(time [s], true pose (6,), true velocity (6,)) of the simulated platen."""
        if self.simulator is None:
            raise DaqError('simulated DAQ: not opened')
        sim = self.simulator
        return sim.time_s, sim.true_pose, sim.true_velocity

    def _require_open(self) -> Simulator:
        if not self._open or self.simulator is None:
            raise DaqError('simulated DAQ is not open')
        return self.simulator


def make_sim_backend(config: DaqConfig) -> SimDaqBackend:
    """Factory registered as ``sim`` (options: see :class:`SimDaqOptions`, plus ``sim_config``)."""
    return SimDaqBackend(
        config, SimDaqOptions.from_mapping(config.options), config.options.get('sim_config')
    )
