"""The controller's numpy oracle: what the compiled control law is tested against.

:class:`ControllerOracle` is a :class:`~positioner_control.control.controller.Controller`
whose :meth:`~ControllerOracle.step` is the array code the controller ran before the compiled
:func:`~positioner_control.control.control_law.control_law_step`; it does not run in the graph.
Its step is the law (eq. 16-20, :mod:`positioner_control.reference.sliding_oracle`), allocation
(eq. 9) and limiting (:func:`~positioner_control.reference.allocation_oracle.limit_currents`)
and eq. 24 (:meth:`~positioner_control.control.adaptation.Adaptation.update_packed`). The
tests compare the two step by step; ``bench.bench_controller`` times them side by side. One
difference is intended: the control law takes an invalid or non-finite state as zero (what the
controller node always passed), this oracle uses the given pose for E and S.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_control.control.config import FloatArray
from positioner_control.control.controller import Controller, ControlOutput
from positioner_control.control.setpoint import SetpointSample
from positioner_control.reference.allocation_oracle import (
    AllocationResult,
    allocate_currents,
    limit_currents,
)
from positioner_control.reference.sliding_oracle import (
    sliding_mode_acceleration,
    sliding_mode_control,
    sliding_surface,
    tracking_error,
)


class ControllerOracle(Controller):
    """:class:`Controller` with the numpy step (same state, gains and outputs; slower): the oracle
    of the compiled control law."""

    def step(
        self,
        pose: npt.ArrayLike,
        velocity: npt.ArrayLike,
        setpoint: SetpointSample,
        valid: bool = True,
        applied: bool = True,
    ) -> ControlOutput:
        """The numpy step: law, allocation (eq. 9), limiting and (ASMC) adaptation (eq. 24).

        With ``valid`` False the pose is unknown, with ``applied`` False the commands are not
        applied: either way the output is the bias currents alone (eq. 12) and adaptation and
        the PID integrator hold (E and S still from the given pose).
        """
        x = np.asarray(pose, dtype=np.float64)
        dx = np.asarray(velocity, dtype=np.float64)
        setpoint = self._shaped(x, dx, setpoint, valid and applied)
        if valid and applied and self.kind == 'asmc':
            return self._asmc_step(x, dx, setpoint)
        error = tracking_error(x, setpoint.pose)
        error_rate = dx - setpoint.velocity
        surface = sliding_surface(error, error_rate, self._gains['lambda_gain'])
        gap = self.model.gap_deviation(x)
        if not (valid and applied):
            control = np.zeros(6)
        elif self.kind == 'pid':
            control = self._pid_control(error, error_rate, setpoint)
        else:
            control = self._sliding_mode_control(gap, dx, setpoint, error_rate, surface)
        result = limit_currents(
            self.stage, self.bias_currents, allocate_currents(control, self.allocation)
        )
        limited_control = result.scale * control
        adapt = valid and applied and not result.saturated and not self.frozen
        if adapt:
            self.adaptation.update(surface, dx, gap, limited_control)
        if valid and applied and self.kind == 'pid' and not result.saturated:
            self._integrate(error)
        return self._output(result, limited_control, error, surface, frozen=not adapt)

    def _shaped(
        self, x: FloatArray, dx: FloatArray, setpoint: SetpointSample, start: bool
    ) -> SetpointSample:
        """The setpoint as the controller's shaper shapes it (the same shaper as the law's)."""
        shaper = self.shaper
        if not shaper.started and start and np.all(np.isfinite(x)) and np.all(np.isfinite(dx)):
            shaper.start(x)
        shaper.shape(setpoint)
        return SetpointSample(shaper.pose, shaper.velocity, shaper.acceleration)

    def _asmc_step(self, x: FloatArray, dx: FloatArray, setpoint: SetpointSample) -> ControlOutput:
        """The ASMC period with the packed estimates (same law as the generic path, fewer ops).

        Eq. 17: ``S = dE + Lambda E``; eq. 19: ``U = B_u0_hat^-1 (ddX_d - Theta phi - Lambda dE
        - K S - N sat(S/eps))`` with ``Theta phi = A0_hat dX + B_d0_hat dD + W_c0_hat``; eq. 9
        allocation, limiting; eq. 24 on the packed ``Theta`` unless limited or frozen.
        """
        g, adaptation = self._gains, self.adaptation
        error = x - setpoint.pose
        error_rate = dx - setpoint.velocity
        surface = error_rate + g['lambda_gain'] * error
        regressor = self._regressor
        regressor[:6] = dx
        np.matmul(self.model.gap_jacobian, x - self.model.operating_pose, out=regressor[6:-1])
        layer = surface * self._inverse_epsilon
        np.maximum(layer, -1.0, out=layer)
        np.minimum(layer, 1.0, out=layer)
        demand = (
            setpoint.acceleration
            - adaptation.packed @ regressor
            - g['lambda_gain'] * error_rate
            - g['k_gain'] * surface
            - g['n_gain'] * layer
        )
        control = demand / adaptation.estimates.bu0
        result = limit_currents(
            self.stage, self.bias_currents, allocate_currents(control, self.allocation)
        )
        applied = control if result.scale == 1.0 else result.scale * control
        adapt = not result.saturated and not self._user_frozen
        if adapt:
            adaptation.update_packed(surface, regressor, applied)
        return self._output(result, applied, error, surface, frozen=not adapt)

    def _sliding_mode_control(
        self,
        gap: FloatArray,
        dx: FloatArray,
        setpoint: SetpointSample,
        error_rate: FloatArray,
        surface: FloatArray,
    ) -> FloatArray:
        est, g = self.adaptation.estimates, self._gains
        demand = sliding_mode_acceleration(
            dx,
            gap,
            setpoint.acceleration,
            error_rate,
            surface,
            est.a0,
            est.bd0,
            est.wc0,
            g['lambda_gain'],
            g['k_gain'],
            g['n_gain'],
            g['epsilon'],
        )
        return sliding_mode_control(demand, est.bu0)

    def _pid_control(
        self, error: FloatArray, error_rate: FloatArray, setpoint: SetpointSample
    ) -> FloatArray:
        """Per-axis PID on E; derivative on the measured velocity error; ddX_d feed-forward."""
        g = self._gains
        demand = (
            setpoint.acceleration
            - g['pid_kp'] * error
            - g['pid_ki'] * self._integral
            - g['pid_kd'] * error_rate
        )
        return sliding_mode_control(demand, self.adaptation.nominal.bu0)

    def _integrate(self, error: FloatArray) -> None:
        limit = self._gains['pid_integral_limit']
        self._integral += self.dt_s * error
        np.clip(self._integral, -limit, limit, out=self._integral)

    def _output(
        self,
        result: AllocationResult,
        applied: FloatArray,
        error: FloatArray,
        surface: FloatArray,
        frozen: bool,
    ) -> ControlOutput:
        return ControlOutput(
            currents=result.currents,
            virtual_control=self.model.bias_control + applied,
            wrench_command=self._wrench_of_currents @ result.currents,
            tracking_error=error,
            sliding_surface=surface,
            saturated=result.saturated,
            coil_saturated=result.coil_saturated,
            saturation_scale=result.scale,
            estimate_norms=self.adaptation.norms(),
            adaptation_frozen=frozen,
            coil_power_w=float(result.currents @ result.currents) * self._resistance,
        )
