"""Safety supervisor: the rules the driver enforces whatever the controller sends.

State machine (values equal ``DriverStatus.msg``'s constants)::

    DISARMED --arm()--> ARMED --land() / watchdog--> LANDING --ramp done--> DISARMED
        ^                 |  \\--sensor fault--> LANDING --ramp done--> FAULT
        |                 \\--disarm()--> DISARMED (outputs zero at once)
        \\------ arm() (operator action, sensors OK) ------ FAULT <-- backend exception

Rules applied every period to the current command (in this order):

1. Non-finite or wrong-length commands are rejected (counted); the last valid command is held
   and the watchdog keeps counting, so a stream of bad commands ends in a landing.
2. Per-coil current limit ``|i| <= current_limit_a`` (clamp; over-limit commands counted).
3. Per-coil slew limit ``|di| <= slew_limit_a_s * period_s`` relative to the last output.
4. Total resistive power ``sum R i^2 <= total_power_limit_w``: the whole vector is scaled down
   (direction kept). Rules 2 and 4 always hold; 3 holds except where 4 scales towards zero.
5. Watchdog: once a first command arrived after arming, ``watchdog_periods`` periods without a
   fresh valid command start a landing.
6. Landing: horizontal coils go to zero (slew-limited); the vertical coils all start at the
   mean of their last outputs (so the platen descends level) and ramp linearly to zero over
   ``landing_duration_s`` -- the buoyancy-offloaded platen settles onto its end stops.
7. Outside ARMED and LANDING the output is exactly zero.
8. Arming when steady (:meth:`SafetySupervisor.arm_when_steady`, the driver's
   ``arm_when_steady_s``): the supervisor stays DISARMED, outputs zero, until valid commands
   have arrived with no gap over :data:`STEADY_GAP_PERIODS` periods for the asked number of
   periods in a row, then arms. A loop that is still connecting (DDS discovery stalls the
   processes for up to ~0.35 s at start-up) is never armed into, so its hiccups cannot trip
   the watchdog of a platen that has not yet taken off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from positioner_description import COIL_NAMES, Stage
from positioner_driver.errors import ConfigError, SafetyError

FloatArray = npt.NDArray[np.float64]
COIL_COUNT = len(COIL_NAMES)
STATE_LOG = 'driver state'
"""Prefix of the driver node's log line on every state change: ``driver state ARMED ->
LANDING: <reason>`` (the runner watches for it)."""


class DriverState(IntEnum):
    """Driver states; values are the ``DriverStatus.msg`` constants (UNCONFIGURED = 0)."""

    UNCONFIGURED = 0
    DISARMED = 1
    ARMED = 2
    LANDING = 3
    FAULT = 4


@dataclass(frozen=True)
class SafetyConfig:
    """Limits and timing of the safety supervisor (build with :meth:`from_stage`)."""

    period_s: float
    current_limit_a: float
    slew_limit_a_s: float
    total_power_limit_w: float
    resistance_ohm: float
    vertical: tuple[bool, ...]
    watchdog_periods: int = 20
    landing_duration_s: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            'period_s',
            'current_limit_a',
            'slew_limit_a_s',
            'total_power_limit_w',
            'resistance_ohm',
            'landing_duration_s',
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(f'SafetyConfig.{name} must be positive and finite, got {value}')
        if len(self.vertical) != COIL_COUNT or not any(self.vertical):
            raise ConfigError(
                f'SafetyConfig.vertical: {COIL_COUNT} flags, some True, got {self.vertical}'
            )
        if not 1 <= self.watchdog_periods <= 100000:
            raise ConfigError(
                f'SafetyConfig.watchdog_periods must be in [1, 100000], '
                f'got {self.watchdog_periods}'
            )

    @classmethod
    def from_stage(
        cls,
        stage: Stage,
        period_s: float,
        watchdog_periods: int = 20,
        landing_duration_s: float = 0.5,
    ) -> SafetyConfig:
        """Limits from the stage description (coils section, actuator kinds)."""
        coils = stage.coils
        return cls(
            period_s=period_s,
            current_limit_a=coils.current_limit_a,
            slew_limit_a_s=coils.slew_limit_a_s,
            total_power_limit_w=coils.total_power_limit_w,
            resistance_ohm=coils.resistance_ohm,
            vertical=tuple(a.kind == 'cylindrical' for a in stage.actuators),
            watchdog_periods=watchdog_periods,
            landing_duration_s=landing_duration_s,
        )

    @property
    def max_step_a(self) -> float:
        """Largest per-coil change in one period [A]."""
        return self.slew_limit_a_s * self.period_s

    def power_w(self, currents: FloatArray) -> float:
        """Total resistive power sum R i^2 [W]."""
        return float(self.resistance_ohm * np.dot(currents, currents))


def validate_command(command: npt.ArrayLike) -> FloatArray | None:
    """The command as a float (8,) array, or None if it has the wrong length or is non-finite."""
    try:
        array = np.asarray(command, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    if array.shape != (COIL_COUNT,) or not np.all(np.isfinite(array)):
        return None
    return array


STEADY_GAP_PERIODS = 3
"""Most periods between two commands of a stream that counts as steady (rule 8)."""


class SafetySupervisor:
    """Applies the safety rules of the module docstring. Not thread-safe (the driver locks)."""

    def __init__(self, config: SafetyConfig) -> None:
        self.config = config
        self.state = DriverState.DISARMED
        self.fault_reason = ''
        self.landing_reason = ''
        self.rejected_commands = 0
        self.clamped_commands = 0
        self.watchdog_trips = 0
        self.output = np.zeros(COIL_COUNT)
        self._vertical = np.array(config.vertical, dtype=bool)
        self._target: FloatArray | None = None
        self._age_periods = 0
        self._landing_step = 0
        self._landing_start = 0.0
        self._fault_after_landing = False
        self._sensors_ok: bool | None = None
        self._sensor_reason = 'no sensor sample yet'
        self._arm_after = 0  # rule 8: periods of steady commands still wanted (0 = not asked)
        self._steady_periods = 0
        self._offer_age = STEADY_GAP_PERIODS + 1

    # -- operator requests ------------------------------------------------------------------
    def arm(self) -> None:
        """Enable outputs (from DISARMED or FAULT; needs the last sensor check to be OK)."""
        if self.state == DriverState.ARMED:
            return
        if self.state == DriverState.LANDING:
            raise SafetyError('cannot arm while landing; wait for the landing to finish')
        if not self._sensors_ok:
            raise SafetyError(f'cannot arm: {self._sensor_reason}')
        self._arm_after = 0
        self.state = DriverState.ARMED
        self.fault_reason = ''
        self._target = None
        self._age_periods = 0

    def arm_when_steady(self, periods: int) -> None:
        """Arm once the command stream has been steady for ``periods`` periods (rule 8).

        From DISARMED or FAULT (as :meth:`arm`); outputs stay zero until then. :meth:`arm`,
        :meth:`disarm` and a fault cancel the request.
        """
        if periods < 1:
            raise ConfigError(f'arm_when_steady: periods must be >= 1, got {periods}')
        if self.state in (DriverState.ARMED, DriverState.LANDING):
            raise SafetyError(f'cannot wait to arm while {self.state.name}')
        self._arm_after = periods
        self._steady_periods = 0
        self._offer_age = STEADY_GAP_PERIODS + 1

    @property
    def arm_pending(self) -> bool:
        """True while :meth:`arm_when_steady` waits for a steady command stream."""
        return self._arm_after > 0

    def disarm(self) -> None:
        """Outputs to zero at once (the platen sinks onto its stops under 5 % of its weight)."""
        self._arm_after = 0
        if self._fault_after_landing:
            self.state = DriverState.FAULT
        elif self.state != DriverState.FAULT:
            self.state = DriverState.DISARMED
        self._stop_outputs()

    def land(self, reason: str = 'land requested') -> None:
        """Start the controlled landing ramp (no-op unless ARMED)."""
        if self.state != DriverState.ARMED:
            return
        self.state = DriverState.LANDING
        self.fault_reason = reason if self._fault_after_landing else ''
        self.landing_reason = reason
        self._landing_step = 0
        self._landing_start = float(np.mean(self.output[self._vertical]))
        self._target = None

    def fault(self, reason: str, *, land: bool = True) -> None:
        """Enter FAULT: via the landing ramp if ``land`` and outputs are live, else at once."""
        if land and self.state == DriverState.ARMED:
            self._fault_after_landing = True
            self.land(reason)
            return
        if land and self.state == DriverState.LANDING:
            self._fault_after_landing = True
            self.fault_reason = self.fault_reason or reason
            return
        self.state = DriverState.FAULT
        self.fault_reason = reason
        self._arm_after = 0
        self._stop_outputs()

    # -- command stream ---------------------------------------------------------------------
    def submit(self, command: npt.ArrayLike) -> bool:
        """Offer a controller command [A]; True if accepted as the new target."""
        array = validate_command(command)
        if array is not None and self._arm_after and self.state != DriverState.ARMED:
            self._offer_age = 0  # rule 8: counts towards arming, is not a target yet
            return False
        if array is None or self.state != DriverState.ARMED:
            self.rejected_commands += 1
            return False
        limit = self.config.current_limit_a
        if np.any(np.abs(array) > limit) or self.config.power_w(array) > (
            self.config.total_power_limit_w
        ):
            self.clamped_commands += 1
        self._target = array
        self._age_periods = 0
        return True

    @property
    def command_age_periods(self) -> int:
        """Periods since the last valid command (0 = fresh this period)."""
        return self._age_periods

    # -- once per period --------------------------------------------------------------------
    def step(self, sensors_ok: bool, sensor_reason: str = '') -> FloatArray:
        """Advance one period and return the coil currents to apply [A] (a copy)."""
        self._sensors_ok = sensors_ok
        self._sensor_reason = sensor_reason or ('sensors OK' if sensors_ok else 'sensor fault')
        if not sensors_ok and self.state in (DriverState.ARMED, DriverState.LANDING):
            self.fault(f'sensor fault: {self._sensor_reason}')
        if self._arm_after:
            self._count_steady()
        if self.state == DriverState.ARMED and self._target is not None:
            if self._age_periods >= self.config.watchdog_periods:
                self.watchdog_trips += 1
                self.land(f'watchdog: no command for {self._age_periods} periods')
        if self.state == DriverState.ARMED:
            target = self._target if self._target is not None else np.zeros(COIL_COUNT)
            self.output = self.limit(target, self.output)
            self._age_periods += 1
        elif self.state == DriverState.LANDING:
            self.output = self.limit(self._landing_target(), self.output)
            self._landing_step += 1
            elapsed = self._landing_step * self.config.period_s
            if elapsed >= self.config.landing_duration_s and not np.any(self.output):
                self._finish_landing()
        else:
            self.output = np.zeros(COIL_COUNT)
        return self.output.copy()

    def limit(self, target: FloatArray, previous: FloatArray) -> FloatArray:
        """Apply rules 2-4 (current clamp, slew, power) to ``target`` given ``previous``."""
        cfg = self.config
        clamped = np.clip(target, -cfg.current_limit_a, cfg.current_limit_a)
        step = cfg.max_step_a
        slewed = previous + np.clip(clamped - previous, -step, step)
        slewed = np.clip(slewed, -cfg.current_limit_a, cfg.current_limit_a)
        power = cfg.power_w(slewed)
        if power > cfg.total_power_limit_w:
            slewed = slewed * math.sqrt(cfg.total_power_limit_w / power)
        return slewed

    def _count_steady(self) -> None:
        """Rule 8, once per period while an arm is pending."""
        steady = self._offer_age <= STEADY_GAP_PERIODS
        self._steady_periods = self._steady_periods + 1 if steady else 0
        self._offer_age += 1
        if self._steady_periods >= self._arm_after and self._sensors_ok:
            self.arm()

    def _landing_target(self) -> FloatArray:
        cfg = self.config
        t = self._landing_step * cfg.period_s
        fraction = max(0.0, 1.0 - t / cfg.landing_duration_s)
        target = np.zeros(COIL_COUNT)
        target[self._vertical] = self._landing_start * fraction
        return target

    def _finish_landing(self) -> None:
        if self._fault_after_landing:
            self.state = DriverState.FAULT
        else:
            self.state = DriverState.DISARMED
            self.fault_reason = ''
        self._stop_outputs()

    def _stop_outputs(self) -> None:
        self.output = np.zeros(COIL_COUNT)
        self._target = None
        self._age_periods = 0
        self._fault_after_landing = False
