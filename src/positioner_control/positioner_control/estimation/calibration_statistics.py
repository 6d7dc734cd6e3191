"""The statistics of the sensor-calibration monitor (``estimation.calibration_monitor``).

The gain test's fit through zero with its t statistic, and the model filter's response to an
offset step on one sensor (the offset-change CUSUM's estimate; paper eq. 5-13 is the filter's
model).
"""

from __future__ import annotations

import numpy as np

from positioner_control.estimation.model_filter import ModelFilter, ModelFilterDesign
from positioner_control.estimation.sensor_model import FloatArray

AXES = 6


def gain_regression(
    force: FloatArray, accel: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per column the slope of ``force`` on ``accel`` through zero, its t statistic and the
    RMS of ``accel`` (blocks in rows)."""
    blocks = accel.shape[0]
    power = np.sum(accel**2, axis=0)
    safe = np.where(power > 0.0, power, 1.0)
    slope = np.sum(force * accel, axis=0) / safe
    residual = force - slope * accel
    variance = np.sum(residual**2, axis=0) / max(blocks - 1, 1)
    spread = np.sqrt(variance / safe)
    t = np.where(spread > 0.0, slope / np.where(spread > 0.0, spread, 1.0), 0.0)
    return slope, t, np.sqrt(power / blocks)


def step_response_sums(
    design: ModelFilterDesign, jacobian: FloatArray, pose: FloatArray, samples: int = 200
) -> FloatArray:
    """Per sensor ``i`` the cumulative sums (6, samples) of its normalised innovation after a
    unit offset step on it (``sum(r[:n])`` of the module docstring), from the numpy filter."""
    sensor_std = np.sqrt(np.diag(jacobian @ design.innovation_covariance @ jacobian.T))
    sums = np.empty((AXES, samples))
    for i in range(AXES):
        model = ModelFilter(design)
        model.reset(pose)
        step = np.linalg.solve(jacobian, np.eye(AXES)[i] * sensor_std[i])
        response = np.empty(samples)
        for k in range(samples):
            model.predict(1)
            response[k] = (jacobian[i] @ model.correct(pose + step)) / sensor_std[i]
        sums[i] = np.cumsum(response)
    return sums
