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
        return AdaptiveEstimates(self.a0.copy(), self.bd0.copy(), self.bu0.copy(),
                                 self.wc0.copy())

    def norms(self) -> tuple[float, float, float, float]:
        """Frobenius norms of (A0_hat, B_d0_hat, B_u0_hat, W_c0_hat)."""
        return (math.sqrt(float(np.vdot(self.a0, self.a0))),
                math.sqrt(float(np.vdot(self.bd0, self.bd0))),
                math.sqrt(float(np.vdot(self.bu0, self.bu0))),
                math.sqrt(float(np.vdot(self.wc0, self.wc0))))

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
                raise ConfigError(f'{name}: shape {arrays[name].shape} does not match '
                                  f'{getattr(like, name).shape}')
            if not np.all(np.isfinite(arrays[name])):
                raise ConfigError(f'{name}: values must be finite')
        return cls(**arrays)


class Adaptation:
    """The adaptive laws of eq. 24 with sigma-modification, projection and freezing."""

    def __init__(self, nominal: AdaptiveEstimates, config: ControllerConfig, dt_s: float) -> None:
        if not dt_s > 0.0:
            raise ConfigError(f'dt_s must be > 0, got {dt_s}')
        self.nominal = nominal.copy()
        self.estimates = nominal.copy()
        self.dt_s = dt_s
        self.configure(config)

    def configure(self, config: ControllerConfig) -> None:
        """Take new gains (estimates kept)."""
        self._gamma = [config.array(name) for name in
                       ('gamma_a', 'gamma_bd', 'gamma_bu', 'gamma_wc')]
        self._sigma = [config.array(name) for name in
                       ('sigma_a', 'sigma_bd', 'sigma_bu', 'sigma_wc')]
        ref = self.nominal if config.leak_to_nominal else _zeros_like(self.nominal)
        self._ref = ref
        magnitude = np.abs(self.nominal.bu0)
        sign = np.sign(self.nominal.bu0)
        bounds = (sign * magnitude * config.bu_lower_fraction,
                  sign * magnitude * config.bu_upper_fraction)
        self._bu_low = np.minimum(*bounds)
        self._bu_high = np.maximum(*bounds)

    def reset(self) -> None:
        """Back to the nominal estimates."""
        self.estimates = self.nominal.copy()

    def update(self, surface: FloatArray, velocity: FloatArray, gap_deviation: FloatArray,
               control: FloatArray) -> None:
        """One explicit-Euler step of eq. 24, then the B_u0 projection."""
        est, ref, dt = self.estimates, self._ref, self.dt_s
        g_a, g_bd, g_bu, g_wc = self._gamma
        s_a, s_bd, s_bu, s_wc = self._sigma
        est.a0 += (dt * g_a)[:, None] * (np.outer(surface, velocity)
                                         - s_a[:, None] * (est.a0 - ref.a0))
        est.bd0 += (dt * g_bd)[:, None] * (np.outer(surface, gap_deviation)
                                           - s_bd[:, None] * (est.bd0 - ref.bd0))
        est.bu0 += dt * g_bu * (surface * control - s_bu * (est.bu0 - ref.bu0))
        est.wc0 += dt * g_wc * (surface - s_wc * (est.wc0 - ref.wc0))
        np.clip(est.bu0, self._bu_low, self._bu_high, out=est.bu0)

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
    return AdaptiveEstimates(np.zeros_like(estimates.a0), np.zeros_like(estimates.bd0),
                             np.zeros_like(estimates.bu0), np.zeros_like(estimates.wc0))
