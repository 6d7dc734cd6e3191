"""A small PD position loop for the driver's tests (stands in for estimator + controller).

Pose from the six distances by the sensor Jacobian at the operating pose (the targets are flat,
so translations are exact), a PD law with a filtered derivative, the eq. 12 bias and the eq. 9
allocation. Good enough to levitate and hold the simulated platen at 2 mm.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_description import (
    Stage,
    allocation_matrix,
    input_matrix,
    net_gravity_wrench,
    sensor_jacobian,
    sensor_readings,
)

FloatArray = npt.NDArray[np.float64]


class PdLoop:
    """PD + bias controller on the distances; :meth:`command` returns coil currents [A]."""

    def __init__(
        self,
        stage: Stage,
        period_s: float,
        target_z_m: float = 2.0e-3,
        ramp_s: float = 0.4,
        bandwidth_hz: float = 8.0,
    ) -> None:
        self.stage = stage
        self.period_s = period_s
        self.target_z_m = target_z_m
        self.ramp_s = ramp_s
        op = stage.operating_pose
        self._op = op
        self._d_op = sensor_readings(stage, op)
        self._j_inv = np.linalg.inv(sensor_jacobian(stage, op))
        self._bu_inv = np.linalg.inv(input_matrix(stage))
        self._alloc = allocation_matrix()
        self._bias = self._bu_inv @ net_gravity_wrench(stage)
        wn = 2.0 * np.pi * bandwidth_hz
        inertia = np.diag(stage.mass_matrix)
        self._kp = inertia * wn**2
        self._kd = inertia * 2.0 * 0.8 * wn
        self._ki = self._kp * wn / 10.0
        self._last: FloatArray | None = None
        self._vel = np.zeros(6)
        self._integral = np.zeros(6)
        self.time_s = 0.0

    def pose(self, distance: FloatArray) -> FloatArray:
        """Linearized pose estimate [m, rad] from the six distances [m]."""
        return self._op + self._j_inv @ (distance - self._d_op)  # type: ignore[no-any-return]

    def command(self, distance: FloatArray, periods: int = 1) -> FloatArray:
        """Coil currents [A] for one sample of distances [m], ``periods`` after the last."""
        dt = self.period_s * max(1, periods)
        pose = self.pose(distance)
        if self._last is not None:
            raw = (pose - self._last) / dt
            alpha = dt / (dt + 1.0 / (2.0 * np.pi * 60.0))
            self._vel += alpha * (raw - self._vel)
        self._last = pose
        self.time_s += dt
        setpoint = np.zeros(6)
        setpoint[2] = self.target_z_m * min(1.0, self.time_s / self.ramp_s)
        error = pose - setpoint
        self._integral += error * dt
        wrench = -(self._kp * error + self._kd * self._vel + self._ki * self._integral)
        return self._alloc @ (self._bias + self._bu_inv @ wrench)  # type: ignore[no-any-return]
