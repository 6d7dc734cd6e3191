"""The controllers: adaptive sliding mode (eq. 17-24), plain SMC and a per-axis PID baseline.

All three share the bias currents (eq. 12-13), the allocation (eq. 9) and the direction-
preserving current limiting, and return the same :class:`ControlOutput`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from positioner_control.control.adaptation import Adaptation, AdaptiveEstimates
from positioner_control.control.allocation import (
    AllocationResult,
    BoolArray,
    allocate_currents,
    limit_currents,
)
from positioner_control.control.config import CONTROLLER_KINDS, ControllerConfig, FloatArray
from positioner_control.control.model import NominalModel, nominal_model
from positioner_control.control.setpoint import SetpointSample
from positioner_control.control.sliding import (
    sliding_mode_acceleration,
    sliding_mode_control,
    sliding_surface,
    tracking_error,
)
from positioner_control.errors import ConfigError
from positioner_description import Stage, current_gains, force_kinematics_matrix


@dataclass(frozen=True)
class ControlOutput:
    """Everything one control step produced.

    ``currents`` (8,) [A]; ``virtual_control`` U = U_bias + U_ctrl (eq. 13) after limiting (6,)
    [A]; ``wrench_command`` the nominal wrench of ``currents`` at the operating point (6,)
    [N, N m]; ``tracking_error`` E (eq. 16); ``sliding_surface`` S (eq. 17); ``saturated``;
    ``coil_saturated`` (8,); ``saturation_scale`` in [0, 1]; ``estimate_norms`` Frobenius norms
    of (A0, B_d0, B_u0, W_c0) hats; ``adaptation_frozen``; ``coil_power_w`` [W].
    """

    currents: FloatArray
    virtual_control: FloatArray
    wrench_command: FloatArray
    tracking_error: FloatArray
    sliding_surface: FloatArray
    saturated: bool
    coil_saturated: BoolArray
    saturation_scale: float
    estimate_norms: tuple[float, float, float, float]
    adaptation_frozen: bool
    coil_power_w: float


def nominal_estimates(model: NominalModel) -> AdaptiveEstimates:
    """The estimates' nominal values: A0, B_d0, diag(B_u0) and W_c0 = 0 (eq. 19)."""
    a0, bd0, bu0 = model.normalised()
    return AdaptiveEstimates(a0=a0, bd0=bd0, bu0=np.diag(bu0).copy(), wc0=np.zeros(6))


class Controller:
    """One control law behind the common interface; build it with :func:`make_controller`."""

    def __init__(self, kind: str, stage: Stage, config: ControllerConfig, dt_s: float) -> None:
        if kind not in CONTROLLER_KINDS:
            raise ConfigError(f'controller must be one of {CONTROLLER_KINDS}, got {kind!r}')
        self.kind = kind
        self.stage = stage
        self.dt_s = float(dt_s)
        self.model = nominal_model(stage)
        self.adaptation = Adaptation(nominal_estimates(self.model), config, self.dt_s)
        self._wrench_of_currents = force_kinematics_matrix(stage, self.model.operating_pose) * (
            current_gains(stage, np.full(len(stage.actuators), stage.air_gap_m))
        )
        self._integral = np.zeros(6)
        self._regressor = np.zeros(self.adaptation.packed.shape[1])
        self._regressor[-1] = 1.0
        self._user_frozen = False
        self._resistance = stage.coils.resistance_ohm
        self.configure(config)

    @property
    def config(self) -> ControllerConfig:
        """The active gains."""
        return self._config

    @property
    def estimates(self) -> AdaptiveEstimates:
        """The current adaptive estimates (nominal and constant for 'smc' and 'pid')."""
        return self.adaptation.estimates

    @property
    def frozen(self) -> bool:
        """True when adaptation was frozen by :meth:`freeze` (or the law never adapts)."""
        return self._user_frozen or self.kind != 'asmc'

    def configure(self, config: ControllerConfig) -> None:
        """Take new gains live; estimates and the PID integrator are kept."""
        self._config = config
        self.adaptation.configure(config)
        names = (
            'lambda_gain',
            'k_gain',
            'n_gain',
            'epsilon',
            'pid_kp',
            'pid_ki',
            'pid_kd',
            'pid_integral_limit',
        )
        self._gains = {name: config.array(name) for name in names}
        self._inverse_epsilon = 1.0 / self._gains['epsilon']

    def reset(self) -> None:
        """Estimates back to nominal, PID integrator to zero."""
        self.adaptation.reset()
        self._integral[:] = 0.0

    def freeze(self, frozen: bool) -> None:
        """Freeze (True) or release (False) adaptation."""
        self._user_frozen = bool(frozen)

    def save(self, path: str | Path) -> None:
        """Save the adaptive estimates (JSON)."""
        self.adaptation.save(path)

    def load(self, path: str | Path) -> None:
        """Load adaptive estimates saved by :meth:`save`."""
        self.adaptation.load(path)

    def step(
        self,
        pose: npt.ArrayLike,
        velocity: npt.ArrayLike,
        setpoint: SetpointSample,
        valid: bool = True,
    ) -> ControlOutput:
        """One control period: law, allocation (eq. 9), limiting and (ASMC) adaptation (eq. 24).

        With ``valid`` False the pose is unknown: the output is the bias currents alone
        (eq. 12) and adaptation and the PID integrator hold.
        """
        x = np.asarray(pose, dtype=np.float64)
        dx = np.asarray(velocity, dtype=np.float64)
        if valid and self.kind == 'asmc':
            return self._asmc_step(x, dx, setpoint)
        error = tracking_error(x, setpoint.pose)
        error_rate = dx - setpoint.velocity
        surface = sliding_surface(error, error_rate, self._gains['lambda_gain'])
        gap = self.model.gap_deviation(x)
        if not valid:
            control = np.zeros(6)
        elif self.kind == 'pid':
            control = self._pid_control(error, error_rate, setpoint)
        else:
            control = self._sliding_mode_control(gap, dx, setpoint, error_rate, surface)
        result = limit_currents(self.stage, self.model.bias_currents, allocate_currents(control))
        applied = result.scale * control
        adapt = valid and not result.saturated and not self.frozen
        if adapt:
            self.adaptation.update(surface, dx, gap, applied)
        if valid and self.kind == 'pid' and not result.saturated:
            self._integrate(error)
        return self._output(result, applied, error, surface, frozen=not adapt)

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
        result = limit_currents(self.stage, self.model.bias_currents, allocate_currents(control))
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


def make_controller(
    kind: str, stage: Stage, config: ControllerConfig | None = None, dt_s: float = 1e-3
) -> Controller:
    """Build the controller ``kind`` ('asmc' | 'smc' | 'pid') for ``stage`` at period ``dt_s``.

    'smc' is the law of eq. 19 with the estimates frozen at nominal; 'pid' a per-axis PID
    with the same bias, allocation and limits.
    """
    return Controller(kind, stage, config if config is not None else ControllerConfig(), dt_s)
