"""The driver on the fake NI card (``fake_nidaqmx``), for the NI backend's driver tests.

Sensors at the operating pose (with noise, so no sensor reads STALE), amplifiers whose current
monitors follow the AO commands but for the coils in ``opened``; armed, hover currents at hand.
"""

from __future__ import annotations

from typing import Any

import fake_nidaqmx
import numpy as np
import yaml

from positioner_description import Stage, sensor_readings
from positioner_driver.calibration import Calibration, default_calibration_path
from positioner_driver.daq import DaqConfig, create_backend
from positioner_driver.driver import Driver
from positioner_driver.nidaqmx_backend import NidaqmxBackend
from positioner_sim import equilibrium_currents

LAB = 'calibration_lab_example.yaml'
"""The shipped lab calibration file (NI channel map, current monitors, fault lines)."""


def lab_raw() -> dict[str, Any]:
    """The lab calibration file as YAML data (to edit into bad entries)."""
    raw: dict[str, Any] = yaml.safe_load(default_calibration_path(LAB).read_text('utf-8'))
    return raw


def make_backend(stage: Stage, calibration: Calibration, **options: object) -> NidaqmxBackend:
    """The ``nidaqmx`` backend at 1 kHz with ``options``."""
    made = create_backend('nidaqmx', DaqConfig(stage, calibration, 1000.0, options))
    assert isinstance(made, NidaqmxBackend)
    return made


class NiRig:
    """An armed :class:`Driver` on the ``nidaqmx`` backend against the fake module ``fake``."""

    def __init__(
        self, stage: Stage, lab: Calibration, fake: Any, timing: str, amplifier_lag: int = 0
    ) -> None:
        self.stage, self.lab, self.fake = stage, lab, fake
        self.opened: set[int] = set()
        if lab.current_monitors is not None:
            fake.monitor = fake_nidaqmx.amplifiers(
                lab.volts_to_amps, lab.current_monitors.amps_to_volts, self.opened, amplifier_lag
            )
        self.rng = np.random.default_rng(11)
        self.volts = lab.metres_to_volts(sensor_readings(stage, stage.operating_pose))
        options = {'timing': timing}
        backend = create_backend('nidaqmx', DaqConfig(stage, lab, 1000.0, options))
        self.driver = Driver(backend, stage, lab)
        self.capabilities = self.driver.open()
        self._sense()
        self.driver.cycle()
        self.driver.arm()
        self.hover = equilibrium_currents(stage, np.array(stage.operating_pose))

    def _sense(self) -> None:
        self.fake.ai_volts = list(self.volts + self.rng.normal(0.0, 1e-3, 6))

    def run(self, cycles: int, command: Any = None) -> list[list[bool]]:
        """``cycles`` cycles commanding ``command(k)`` (default the hover currents); the failed
        flags after each."""
        flags = []
        for k in range(cycles):
            self.driver.submit_command(self.hover if command is None else command(k))
            self._sense()
            self.driver.cycle()
            flags.append(self.driver.coil_failed.tolist())
        return flags

    def written_amps(self) -> Any:
        """The coil currents of the last AO write [A]."""
        ao = [t for t in self.fake.tasks if t.name == 'positioner_coils'][-1]
        return self.lab.volts_to_amps(ao.writes[-1][0])
