"""The baseline controllers 'pid_aw' and 'lqg' behind :class:`~.controller.Controller`'s interface.

Both compute a commanded acceleration per unit inertia ``w`` (6,) (:mod:`.pid`, :mod:`.lqg`)
and share with the ASMC the bias currents (eq. 12-13), the allocation ``u = P U`` (eq. 9) with
``U_ctrl = B_u0^-1 w`` and the direction-preserving current and power limiting (eq. 13, the
compiled ``_limit`` of :mod:`.control_law` with the stage description's limits). The limited
command ``s w`` is handed back to the law (back-calculation, filter prediction). Plain numpy:
one step costs a few tens of microseconds.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from positioner_control.control import control_law as law
from positioner_control.control.allocation import allocation_error
from positioner_control.control.config import ControllerConfig, FloatArray
from positioner_control.control.controller import Controller, ControlOutput, _control_output
from positioner_control.control.lqg import LqgLaw, lqg_design
from positioner_control.control.pid import PidLaw, pole_placement_gains
from positioner_control.control.setpoint import SetpointSample
from positioner_control.control.setpoint_shaper import ShaperLimits
from positioner_control.errors import ConfigError
from positioner_control.estimation.config import EstimatorConfig
from positioner_control.estimation.estimator import pose_noise_std
from positioner_description import Stage

BASELINE_KINDS = ('pid_aw', 'lqg')
"""The laws :class:`BaselineController` runs."""

_NO_NORMS = (0.0, 0.0, 0.0, 0.0)


class BaselineController(Controller):
    """'pid_aw' (:class:`~.pid.PidLaw`) or 'lqg' (:class:`~.lqg.LqgLaw`); same outputs.

    ``sliding_surface`` reports ``dE + Lambda E`` (eq. 17) for comparison only, and
    ``estimate_norms`` zeros: neither law adapts.
    """

    def __init__(
        self,
        kind: str,
        stage: Stage,
        config: ControllerConfig,
        dt_s: float,
        shaper_limits: ShaperLimits | None = None,
    ) -> None:
        if kind not in BASELINE_KINDS:
            raise ConfigError(f'baseline controller must be one of {BASELINE_KINDS}, got {kind!r}')
        self._law: PidLaw | LqgLaw | None = None
        self._pose_noise = pose_noise_std(stage, EstimatorConfig())
        super().__init__(kind, stage, config, dt_s, shaper_limits)
        self._inverse_bu0 = 1.0 / self.adaptation.nominal.bu0

    @property
    def law(self) -> PidLaw | LqgLaw:
        """The running law (its integrator or filter state)."""
        assert self._law is not None
        return self._law

    def configure(self, config: ControllerConfig) -> None:
        """Take new gains live; the PID integrator and the LQG filter state are kept."""
        super().configure(config)
        old = self._law
        if self.kind == 'pid_aw':
            gains = pole_placement_gains(self.model, config.array('pid_bandwidth'))
            pid = PidLaw(self.model, gains, self.dt_s)
            if isinstance(old, PidLaw):
                pid.integral[:] = old.integral
            self._law = pid
            return
        design = lqg_design(
            self.model,
            self.dt_s,
            config.array('lqg_bandwidth'),
            config.array('lqg_observer_bandwidth'),
            np.maximum(self._pose_noise, 1e-12),
            config.lqg_delay_samples,
        )
        lqg = LqgLaw(self.model, design)
        if isinstance(old, LqgLaw):
            lqg.continue_from(old)
        self._law = lqg

    def reset(self) -> None:
        """PID integrator to zero; the LQG filter restarts from the next pose."""
        super().reset()
        self.law.reset()

    def step(
        self,
        pose: npt.ArrayLike,
        velocity: npt.ArrayLike,
        setpoint: SetpointSample,
        valid: bool = True,
        applied: bool = True,
    ) -> ControlOutput:
        """One control period, as :meth:`Controller.step`: law, eq. 9 allocation, eq. 13 limit.

        Invalid pose: bias currents, the PID integrator holds and the LQG filter restarts at
        the next valid pose. Not ``applied``: bias currents, nothing integrates, the LQG filter
        restarts once the commands are applied (bumpless).
        """
        state = self._state
        state[0] = pose
        state[1] = velocity
        valid = bool(valid) and bool(np.all(np.isfinite(state)))
        if not valid:
            state[:] = 0.0
        shaper = self.shaper
        if not shaper.started and valid and applied:
            shaper.start(state[0])
        limited = shaper.shape(setpoint)
        error = state[0] - shaper.pose
        surface = state[1] - shaper.velocity + self._gains['lambda_gain'] * error
        active = valid and bool(applied)
        current_law = self.law
        if active:
            demand = current_law.demand(
                state[0], state[1], shaper.pose, shaper.velocity, shaper.acceleration
            )
        else:
            demand = np.zeros(6)
            if isinstance(current_law, LqgLaw):
                current_law.reset()
        control = demand * self._inverse_bu0
        currents = np.empty(self._bias.shape[0])
        coil_saturated = np.empty(self._bias.shape[0], dtype=np.bool_)
        code, scale = law._limit(
            self._bias,
            self._maps[law.M_ALLOCATION] @ control,
            self._scalars,
            currents,
            coil_saturated,
        )
        if code != law.OK:
            raise allocation_error(
                code == law.BIAS_OVER_POWER_LIMIT,
                self._bias,
                self.stage.coils.current_limit_a,
                self.stage.coils.total_power_limit_w,
            )
        if active:
            current_law.update(scale * demand)
        virtual: FloatArray = self.model.bias_control + scale * control
        return _control_output(
            currents=currents,
            virtual_control=virtual,
            wrench_command=self._wrench_of_currents @ currents,
            tracking_error=error,
            sliding_surface=surface,
            saturated=scale < 1.0,
            coil_saturated=coil_saturated,
            saturation_scale=float(scale),
            estimate_norms=_NO_NORMS,
            adaptation_frozen=True,
            coil_power_w=float(currents @ currents) * self._resistance,
            setpoint_limited=limited,
        )
