"""Adaptive estimates of A0, B_d0, B_u0, W_c0 with sigma-modification (paper eq. 21-24).

Discretised with explicit Euler at the control period ``dt``::

    A0_hat  += dt Gamma_1 (S dX^T   - Sigma_1 (A0_hat  - A0_ref))
    Bd0_hat += dt Gamma_2 (S dD^T   - Sigma_2 (Bd0_hat - Bd0_ref))
    Bu0_hat += dt Gamma_3 (S U^T    - Sigma_3 (Bu0_hat - Bu0_ref))   (diagonal only)
    Wc0_hat += dt Gamma_4 (S        - Sigma_4 (Wc0_hat - Wc0_ref))

``Gamma_i``, ``Sigma_i`` are diagonal (6-vectors, row-wise). The paper's eq. 24 leaks towards
zero (``*_ref = 0``); with ``leak_to_nominal`` the leak pulls towards the nominal model instead,
which keeps the same boundedness argument (eq. 25) with a residual set set by the distance of
the plant from nominal, and never drives B_u0_hat towards a singular zero. B_u0_hat is kept
diagonal with each entry projected into [lower, upper] x nominal (same sign), so it stays
invertible (eq. 19 assumes it).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from positioner_control.control.config import ControllerConfig, FloatArray
from positioner_control.errors import ConfigError

_FIELDS = ('a0', 'bd0', 'bu0', 'wc0')


@dataclass
class AdaptiveEstimates:
    """Current estimates (mutable, updated in place by :class:`Adaptation`).

    ``a0`` (6, 6) [1/s], ``bd0`` (6, 8) [1/s^2], ``bu0`` diagonal (6,) [m/(s^2 A)],
    ``wc0`` (6,) [m/s^2, rad/s^2]; all per unit inertia (``M^-1`` folded in, eq. 19).
    """

    a0: FloatArray
    bd0: FloatArray
    bu0: FloatArray
    wc0: FloatArray

    def copy(self) -> AdaptiveEstimates:
        """A deep copy."""
        return AdaptiveEstimates(self.a0.copy(), self.bd0.copy(), self.bu0.copy(), self.wc0.copy())

    def norms(self) -> tuple[float, float, float, float]:
        """Frobenius norms of (A0_hat, B_d0_hat, B_u0_hat, W_c0_hat)."""
        return (
            math.sqrt(float(np.vdot(self.a0, self.a0))),
            math.sqrt(float(np.vdot(self.bd0, self.bd0))),
            math.sqrt(float(np.vdot(self.bu0, self.bu0))),
            math.sqrt(float(np.vdot(self.wc0, self.wc0))),
        )

    def to_json(self) -> str:
        """The estimates as a JSON document (lists of floats)."""
        return json.dumps({name: getattr(self, name).tolist() for name in _FIELDS})

    @classmethod
    def from_json(cls, text: str, like: AdaptiveEstimates) -> AdaptiveEstimates:
        """Parse :meth:`to_json` output; shapes must match ``like``."""
        try:
            raw = json.loads(text)
            arrays = {name: np.array(raw[name], dtype=np.float64) for name in _FIELDS}
        except (ValueError, KeyError, TypeError) as error:
            raise ConfigError(f'not an adaptive-estimates file: {error}') from error
        for name in _FIELDS:
            if arrays[name].shape != getattr(like, name).shape:
                raise ConfigError(
                    f'{name}: shape {arrays[name].shape} does not match '
                    f'{getattr(like, name).shape}'
                )
            if not np.all(np.isfinite(arrays[name])):
                raise ConfigError(f'{name}: values must be finite')
        return cls(**arrays)


class Adaptation:
    """The adaptive laws of eq. 24 with sigma-modification, projection and freezing.

    A0_hat, B_d0_hat and W_c0_hat are stored packed in one (6, 15) matrix
    ``Theta = [A0_hat | B_d0_hat | W_c0_hat]`` with the regressor ``phi = [dX; dD; 1]``, so the
    bracket of eq. 19 needs one product ``Theta phi`` and eq. 24 one outer product per step;
    :attr:`estimates` exposes views of it. Per element the Euler step is rewritten as
    ``theta <- theta (1 - dt g s) + dt g s theta_ref + dt g S_i phi_j`` (same arithmetic).
    """

    def __init__(self, nominal: AdaptiveEstimates, config: ControllerConfig, dt_s: float) -> None:
        if not dt_s > 0.0:
            raise ConfigError(f'dt_s must be > 0, got {dt_s}')
        self.nominal = nominal.copy()
        self.dt_s = dt_s
        inputs = nominal.a0.shape[1] + nominal.bd0.shape[1] + 1
        self._theta = np.empty((6, inputs))
        self._outer = np.empty((6, inputs))
        self._bu0 = np.empty(6)
        self._estimates = self._views()
        self.estimates = nominal
        self.configure(config)

    def _views(self) -> AdaptiveEstimates:
        a, d = self.nominal.a0.shape[1], self.nominal.bd0.shape[1]
        theta = self._theta
        return AdaptiveEstimates(theta[:, :a], theta[:, a : a + d], self._bu0, theta[:, a + d])

    @property
    def estimates(self) -> AdaptiveEstimates:
        """The current estimates (views of the packed storage, updated in place)."""
        return self._estimates

    @estimates.setter
    def estimates(self, values: AdaptiveEstimates) -> None:
        for name in _FIELDS:
            getattr(self._estimates, name)[...] = getattr(values, name)

    @property
    def packed(self) -> FloatArray:
        """``Theta = [A0_hat | B_d0_hat | W_c0_hat]``, (6, 15), live (do not modify)."""
        return self._theta

    def configure(self, config: ControllerConfig) -> None:
        """Take new gains (estimates kept)."""
        a, d = self.nominal.a0.shape[1], self.nominal.bd0.shape[1]
        gamma = np.empty_like(self._theta)
        sigma = np.empty_like(self._theta)
        for name, cols in (
            ('a', slice(0, a)),
            ('bd', slice(a, a + d)),
            ('wc', slice(a + d, a + d + 1)),
        ):
            gamma[:, cols] = config.array(f'gamma_{name}')[:, None]
            sigma[:, cols] = config.array(f'sigma_{name}')[:, None]
        ref = self.nominal if config.leak_to_nominal else _zeros_like(self.nominal)
        self._ref = ref
        ref_theta = np.hstack([ref.a0, ref.bd0, ref.wc0[:, None]])
        self._step_gain = self.dt_s * gamma
        self._keep = 1.0 - self._step_gain * sigma
        self._leak = self._step_gain * sigma * ref_theta
        gamma_bu, sigma_bu = config.array('gamma_bu'), config.array('sigma_bu')
        self._bu_step_gain = self.dt_s * gamma_bu
        self._bu_keep = 1.0 - self._bu_step_gain * sigma_bu
        self._bu_leak = self._bu_step_gain * sigma_bu * ref.bu0
        magnitude = np.abs(self.nominal.bu0)
        sign = np.sign(self.nominal.bu0)
        bounds = (
            sign * magnitude * config.bu_lower_fraction,
            sign * magnitude * config.bu_upper_fraction,
        )
        self._bu_low = np.minimum(*bounds)
        self._bu_high = np.maximum(*bounds)
        self._theta_gains = np.stack([self._step_gain, self._keep, self._leak])
        self._bu_gains = np.stack(
            [self._bu_step_gain, self._bu_keep, self._bu_leak, self._bu_low, self._bu_high]
        )

    @property
    def theta_gains(self) -> FloatArray:
        """The Euler step of eq. 24 per element of ``Theta``: (step, keep, leak), (3, 6, 15).

        ``theta <- theta keep + leak + step S_i phi_j`` (see the class docstring).
        """
        return self._theta_gains

    @property
    def bu_gains(self) -> FloatArray:
        """The B_u0_hat diagonal's (step, keep, leak, lower bound, upper bound), (5, 6)."""
        return self._bu_gains

    def reset(self) -> None:
        """Back to the nominal estimates."""
        self.estimates = self.nominal

    def update(
        self,
        surface: FloatArray,
        velocity: FloatArray,
        gap_deviation: FloatArray,
        control: FloatArray,
    ) -> None:
        """One explicit-Euler step of eq. 24, then the B_u0 projection."""
        a = self.nominal.a0.shape[1]
        regressor = np.empty(self._theta.shape[1])
        regressor[:a] = velocity
        regressor[a:-1] = gap_deviation
        regressor[-1] = 1.0
        self.update_packed(surface, regressor, control)

    def update_packed(
        self, surface: FloatArray, regressor: FloatArray, control: FloatArray
    ) -> None:
        """:meth:`update` with the regressor ``phi = [dX; dD; 1]`` (15,) already packed."""
        theta, outer = self._theta, self._outer
        np.multiply.outer(surface, regressor, out=outer)
        outer *= self._step_gain
        theta *= self._keep
        theta += self._leak
        theta += outer
        bu0 = self._bu0
        bu0 *= self._bu_keep
        bu0 += self._bu_leak
        bu0 += self._bu_step_gain * surface * control
        np.maximum(bu0, self._bu_low, out=bu0)
        np.minimum(bu0, self._bu_high, out=bu0)

    def norms(self) -> tuple[float, float, float, float]:
        """Frobenius norms of (A0_hat, B_d0_hat, B_u0_hat, W_c0_hat), cheaply."""
        a, d = self.nominal.a0.shape[1], self.nominal.bd0.shape[1]
        columns = np.einsum('ij,ij->j', self._theta, self._theta).tolist()
        return (
            math.sqrt(math.fsum(columns[:a])),
            math.sqrt(math.fsum(columns[a : a + d])),
            math.sqrt(float(self._bu0 @ self._bu0)),
            math.sqrt(columns[a + d]),
        )

    def save(self, path: str | Path) -> None:
        """Write the estimates to ``path`` as JSON."""
        Path(path).write_text(self.estimates.to_json(), encoding='utf-8')

    def load(self, path: str | Path) -> None:
        """Read estimates written by :meth:`save` (B_u0 projected into its bounds)."""
        try:
            text = Path(path).read_text(encoding='utf-8')
        except OSError as error:
            raise ConfigError(f'cannot read adaptive estimates {path}: {error}') from error
        loaded = AdaptiveEstimates.from_json(text, self.nominal)
        np.clip(loaded.bu0, self._bu_low, self._bu_high, out=loaded.bu0)
        self.estimates = loaded


def _zeros_like(estimates: AdaptiveEstimates) -> AdaptiveEstimates:
    return AdaptiveEstimates(
        np.zeros_like(estimates.a0),
        np.zeros_like(estimates.bd0),
        np.zeros_like(estimates.bu0),
        np.zeros_like(estimates.wc0),
    )
