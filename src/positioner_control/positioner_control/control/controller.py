"""The controllers: adaptive sliding mode (eq. 17-24), plain SMC and a per-axis PID baseline.

All three share the bias currents (eq. 12-13), the allocation (eq. 9) and the direction-
preserving current limiting, and return the same :class:`ControlOutput`. A step is one call of
the compiled control law :func:`~positioner_control.control.control_law.control_law_step`; the
numpy oracle it is tested against is
:class:`~positioner_control.reference.controller_oracle.ControllerOracle`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_control.control import control_law as law
from positioner_control.control.adaptation import Adaptation, AdaptiveEstimates
from positioner_control.control.allocation import (
    BoolArray,
    allocation_error,
    bandwidth_scale,
    coil_mask,
    excluded_names,
    reduced_allocation,
)
from positioner_control.control.config import CONTROLLER_KINDS, ControllerConfig, FloatArray
from positioner_control.control.control_law import OUT_SIZE, control_law_step
from positioner_control.control.model import NominalModel, nominal_model
from positioner_control.control.setpoint import SetpointSample
from positioner_control.control.setpoint_shaper import SetpointShaper, ShaperLimits
from positioner_control.errors import CoilFailureError, ConfigError
from positioner_description import (
    Stage,
    allocation_matrix,
    coil_wrench_matrix,
    force_kinematics_matrix,
    gain_gap_slopes,
)


@dataclass(frozen=True)
class ControlOutput:
    """Everything one control step produced.

    ``currents`` (8,) [A]; ``virtual_control`` U = U_bias + U_ctrl (eq. 13) after limiting (6,)
    [A]; ``wrench_command`` the nominal wrench of ``currents`` at the operating point (6,)
    [N, N m]; ``tracking_error`` E (eq. 16); ``sliding_surface`` S (eq. 17); ``saturated``;
    ``coil_saturated`` (8,); ``saturation_scale`` in [0, 1]; ``estimate_norms`` Frobenius norms
    of (A0, B_d0, B_u0, W_c0) hats; ``adaptation_frozen``; ``coil_power_w`` [W];
    ``setpoint_limited``: the setpoint shaper changed the setpoint of this step (a jump or
    rates beyond the limits, approached at the limits).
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
    setpoint_limited: bool = False


def _control_output(**fields: Any) -> ControlOutput:
    """``ControlOutput(**fields)`` without the frozen dataclass's eleven ``object.__setattr__``
    calls (a noticeable part of the step; same object, still frozen)."""
    output: ControlOutput = object.__new__(ControlOutput)
    output.__dict__.update(fields)
    return output


def nominal_estimates(model: NominalModel) -> AdaptiveEstimates:
    """The estimates' nominal values: A0, B_d0, diag(B_u0) and W_c0 = 0 (eq. 19)."""
    a0, bd0, bu0 = model.normalised()
    return AdaptiveEstimates(a0=a0, bd0=bd0, bu0=np.diag(bu0).copy(), wc0=np.zeros(6))


class Controller:
    """One control law behind the common interface; build it with :func:`make_controller`."""

    def __init__(
        self,
        kind: str,
        stage: Stage,
        config: ControllerConfig,
        dt_s: float,
        shaper_limits: ShaperLimits | None = None,
    ) -> None:
        if kind not in CONTROLLER_KINDS:
            raise ConfigError(f'controller must be one of {CONTROLLER_KINDS}, got {kind!r}')
        self.kind = kind
        self.stage = stage
        self.dt_s = float(dt_s)
        self.model = nominal_model(stage)
        self.shaper = SetpointShaper(shaper_limits or ShaperLimits.from_stage(stage), self.dt_s)
        self.adaptation = Adaptation(nominal_estimates(self.model), config, self.dt_s)
        self._wrench_of_currents = coil_wrench_matrix(stage)
        self._integral = np.zeros(6)
        self._regressor = np.zeros(self.adaptation.packed.shape[1])
        self._regressor[-1] = 1.0
        self._user_frozen = False
        self._resistance = stage.coils.resistance_ohm
        # the control law's packed inputs (row names in control_law.py)
        self._kind_code = CONTROLLER_KINDS.index(kind)
        self._state = np.zeros((2, 6))
        self._bias = np.ascontiguousarray(self.model.bias_currents, dtype=np.float64)
        self._bu0 = self.adaptation.estimates.bu0
        self._maps = np.empty((3, len(stage.actuators), 6))
        self._maps[law.M_GAP_JACOBIAN] = self.model.gap_jacobian
        self._maps[law.M_ALLOCATION] = allocation_matrix()
        self._maps[law.M_WRENCH_T] = self._wrench_of_currents.T
        self._excluded = np.zeros(len(stage.actuators), dtype=np.bool_)
        self._gain_scale, self._reference_bias = np.ones(6), self._bias.copy()
        # B_d0 per unit bias current: M^-1 T diag(dk_u/dg) (eq. 5's k_d = dk_u/dg i_bias)
        self._gap_per_bias = self.model.inverse_inertia[:, None] * (
            force_kinematics_matrix(stage, self.model.operating_pose)
            * gain_gap_slopes(stage, np.full(len(stage.actuators), stage.air_gap_m))
        )
        self._scalars = np.empty(law.SCALARS)
        self._scalars[law.S_CURRENT_LIMIT] = stage.coils.current_limit_a
        self._scalars[law.S_RESISTANCE] = stage.coils.resistance_ohm
        self._scalars[law.S_POWER_LIMIT] = stage.coils.total_power_limit_w
        self._scalars[law.S_DT] = self.dt_s
        self._packed_gains = np.empty((law.GAIN_ROWS, 6))
        self._law_estimates: law.LawEstimates = (
            self.adaptation.packed,
            self._bu0,
            self._integral,
        )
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

    @property
    def excluded_coils(self) -> BoolArray:
        """Per coil (8,): excluded from the allocation (a copy; see :meth:`exclude_coils`)."""
        return self._excluded.copy()

    @property
    def allocation(self) -> FloatArray:
        """``P`` of eq. 9 in use (8, 6): over the coils not excluded (read only)."""
        view: FloatArray = self._maps[law.M_ALLOCATION]
        view.flags.writeable = False
        return view

    @property
    def gain_scale(self) -> FloatArray:
        """Per-axis factor (6,) on Lambda and K in use (:func:`~.allocation.bandwidth_scale`;
        ones on eight coils): the law runs ``config`` Lambda, K times this."""
        return self._gain_scale.copy()

    @property
    def bias_currents(self) -> FloatArray:
        """The bias currents ``P U_bias`` (eq. 12) of the allocation in use (8,) [A]."""
        return self._bias.copy()

    def exclude_coils(self, excluded: BoolArray | list[int] | tuple[int, ...]) -> None:
        """Allocate over the coils not ``excluded`` from the next step on (eq. 6, 9 re-solved).

        ``excluded`` is a per-coil bool mask (8,) or a list of coil indices (coil order).
        ``P`` becomes :func:`~.allocation.reduced_allocation` (the same ``B_u``, minimum coil
        power; rows of excluded coils zero) and the bias currents ``P U_bias`` follow, so the
        wrench of every ``U`` is what the eight coils gave: the step after the switch carries
        on from the estimates, gains and integrator as they are. An empty set restores eq. 9.
        The gap stiffness follows the bias (eq. 5: ``k_d = dk_u/dg i_bias``): the nominal
        B_d0 and the B_d0 estimate shift by the change of ``M^-1 T diag(k_d)``, so the model
        term of eq. 19 stays what it was for the coils that carry the weight now. Lambda and K of
        an axis whose bias wrench grew (its force ripple) follow :attr:`gain_scale`. The per-step
        cost does not change (the law reads ``P``, the bias and the estimates from its arrays).

        Raises
        ------
        CoilFailureError
            The remaining coils cannot actuate every DOF, or their bias currents break the
            current or power limit (eq. 13); nothing is changed then.
        """
        raw = np.asarray(excluded)
        mask = raw.astype(np.bool_) if raw.dtype == np.bool_ else coil_mask(raw.tolist())
        if mask.shape != self._excluded.shape:
            raise CoilFailureError(f'excluded coils: expected {self._excluded.size} flags')
        allocation = reduced_allocation(self._wrench_of_currents, self.model.input_matrix, mask)
        bias = allocation @ self.model.bias_control
        coils = self.stage.coils
        power_w = float(bias @ bias) * coils.resistance_ohm
        if float(np.max(np.abs(bias))) > coils.current_limit_a or power_w > (
            coils.total_power_limit_w
        ):
            raise CoilFailureError(
                f'coils {excluded_names(mask)} excluded: the bias currents of the others '
                f'{np.round(bias, 4).tolist()} A ({power_w:.3g} W) break the limits '
                f'{coils.current_limit_a} A, {coils.total_power_limit_w} W'
            )
        shift = self._gap_per_bias * (bias - self._bias)
        self._maps[law.M_ALLOCATION] = allocation
        self._bias[:] = bias
        self._excluded[:] = mask
        self._gain_scale[:] = bandwidth_scale(self._wrench_of_currents, bias, self._reference_bias)
        self.adaptation.nominal.bd0[...] += shift
        self.adaptation.estimates.bd0[...] += shift
        self.configure(self._config)  # the leak of eq. 24 towards the new nominal

    def configure(self, config: ControllerConfig) -> None:
        """Take new gains live (Lambda, K times :attr:`gain_scale`); estimates and the PID
        integrator are kept."""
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
        self._gains['lambda_gain'] *= self._gain_scale
        self._gains['k_gain'] *= self._gain_scale
        self._inverse_epsilon = 1.0 / self._gains['epsilon']
        rows, g = self._packed_gains, self._gains
        for row, name in (
            (law.G_LAMBDA, 'lambda_gain'),
            (law.G_K, 'k_gain'),
            (law.G_N, 'n_gain'),
            (law.G_EPSILON, 'epsilon'),
            (law.G_KP, 'pid_kp'),
            (law.G_KI, 'pid_ki'),
            (law.G_KD, 'pid_kd'),
            (law.G_INTEGRAL_LIMIT, 'pid_integral_limit'),
        ):
            rows[row] = g[name]
        rows[law.G_INV_EPSILON] = self._inverse_epsilon
        rows[law.G_OPERATING_POSE] = self.model.operating_pose
        rows[law.G_BIAS_CONTROL] = self.model.bias_control
        rows[law.G_BU_NOMINAL] = self.adaptation.nominal.bu0
        rows[law.G_BU_STEP : law.G_BU_HIGH + 1] = self.adaptation.bu_gains
        self._law_constants: law.LawConstants = (
            self._packed_gains,
            self.adaptation.theta_gains,
            self._maps,
            self._bias,
            self._scalars,
        )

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
        applied: bool = True,
    ) -> ControlOutput:
        """One control period: law, allocation (eq. 9), limiting and (ASMC) adaptation (eq. 24).

        With ``valid`` False, or a non-finite pose or velocity, the pose is unknown: it is taken
        as zero, the output is the bias currents alone (eq. 12) and adaptation and the PID
        integrator hold. With ``applied`` False the stage does not apply the commands (e.g. the
        driver not yet armed): E and S are formed from the pose, the output is the bias
        currents (eq. 12) and the estimates and integrator hold, so that control starts from
        the bias with nothing wound up once they are applied (a bumpless take-off). One call of
        the compiled :func:`~.control_law.control_law_step`.

        The law follows ``setpoint`` as :attr:`shaper` shapes it (velocity, acceleration and
        travel limits; it starts at rest at the first valid pose whose commands are applied, and
        passes setpoints unchanged before).
        """
        state = self._state
        state[0] = pose
        state[1] = velocity
        shaper = self.shaper
        if not shaper.started and valid and applied and np.all(np.isfinite(state)):
            shaper.start(state[0])
        limited = shaper.shape(setpoint)
        out = np.empty(OUT_SIZE)
        coil_saturated = np.empty(self._bias.shape[0], dtype=np.bool_)
        code, scale, adapted, power_w, norms = control_law_step(
            self._kind_code,
            bool(valid),
            self._user_frozen,
            bool(applied),
            state,
            shaper.pose,
            shaper.velocity,
            shaper.acceleration,
            self._law_constants,
            self._law_estimates,
            out,
            coil_saturated,
        )
        if code != law.OK:
            raise allocation_error(
                code == law.BIAS_OVER_POWER_LIMIT,
                self._bias,
                self.stage.coils.current_limit_a,
                self.stage.coils.total_power_limit_w,
            )
        return _control_output(
            currents=out[law.O_CURRENTS : law.O_VIRTUAL],
            virtual_control=out[law.O_VIRTUAL : law.O_WRENCH],
            wrench_command=out[law.O_WRENCH : law.O_ERROR],
            tracking_error=out[law.O_ERROR : law.O_SURFACE],
            sliding_surface=out[law.O_SURFACE : OUT_SIZE],
            saturated=scale < 1.0,
            coil_saturated=coil_saturated,
            saturation_scale=scale,
            estimate_norms=norms,
            adaptation_frozen=not adapted,
            coil_power_w=power_w,
            setpoint_limited=limited,
        )

    def with_added_currents(self, out: ControlOutput, added_currents: FloatArray) -> ControlOutput:
        """``out`` of :meth:`step` with known currents (8,) [A] added before the limits.

        The calibration check's excitation (:mod:`~.excitation`): the law's currents plus
        ``added_currents`` are limited as the law's command alone (eq. 13: the common factor
        about the bias), so the currents returned are the ones commanded. ``virtual_control``,
        ``wrench_command`` and the adaptation stay the law's.
        """
        currents = np.array(out.currents, dtype=np.float64)
        demand = currents - self._bias + np.asarray(added_currents, dtype=np.float64)
        coil_saturated = np.empty(currents.shape[0], dtype=np.bool_)
        _, scale = law.limit_step(self._bias, demand, self._scalars, currents, coil_saturated)
        return replace(
            out,
            currents=currents,
            saturated=out.saturated or scale < 1.0,
            coil_saturated=coil_saturated | out.coil_saturated,
            saturation_scale=min(out.saturation_scale, scale),
            coil_power_w=float(currents @ currents) * self._scalars[law.S_RESISTANCE],
        )


def make_controller(
    kind: str,
    stage: Stage,
    config: ControllerConfig | None = None,
    dt_s: float = 1e-3,
    shaper_limits: ShaperLimits | None = None,
) -> Controller:
    """Build the controller ``kind`` (one of ``CONTROLLER_KINDS``) for ``stage`` at ``dt_s``.

    'smc' is the law of eq. 19 with the estimates frozen at nominal; 'pid' a per-axis PID with
    a clamped integrator; 'pid_aw' the pole-placement PID with back-calculation anti-windup
    (:mod:`.pid`) and 'lqg' the Kalman filter with disturbance states + LQR (:mod:`.lqg`), both
    :class:`~.baselines.BaselineController`; all with the same bias, allocation and limits.
    Every setpoint is shaped within ``shaper_limits`` (default: the stage description's
    motion limits and travel).
    """
    from positioner_control.control.baselines import BASELINE_KINDS, BaselineController

    factory = BaselineController if kind in BASELINE_KINDS else Controller
    return factory(
        kind,
        stage,
        config if config is not None else ControllerConfig(),
        dt_s,
        shaper_limits,
    )
