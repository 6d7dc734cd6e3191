"""The statistics of the sensor-calibration monitor (``estimation.calibration_monitor``).

Its report (:class:`CalibrationReport`), the gain test's signatures (one per sensor: the
motion the model does not explain when that sensor alone has a gain error) and their fit, and
the model filter's response to an offset step on one sensor (the offset-change CUSUM's
estimate; paper eq. 5-13 is the filter's model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from positioner_control.estimation.model_filter import ModelFilter, ModelFilterDesign
from positioner_control.estimation.sensor_model import FloatArray, SensorModel
from positioner_description import Stage, input_matrix

AXES = 6
CALIBRATION_KINDS = ('offset', 'gain')
"""What a warning names: an offset change (innovation bias) or a gain error."""
SIGNATURE_STEP = 0.01
"""Gain error of the central difference that linearises each signature [1]."""
INDISTINGUISHABLE_COS = 0.95
"""``|cos|`` between two sensors' gain signatures over the window from which the motion
cannot tell them apart [1] (named together)."""


@dataclass(frozen=True)
class CalibrationReport:
    """The monitor's latest judgement (every array per sensor s1..s6).

    Attributes
    ----------
    ready
        True once a whole window has been seen.
    suspect
        Name of the sensor warned about, or None: for a gain the best-fitting hypothesis, for
        an offset the largest statistic.
    kind
        ``'offset'`` or ``'gain'`` (:data:`CALIBRATION_KINDS`) with a suspect, else None.
    offset_cusum, offset_step_m
        The CUSUM now (larger side) [1] and the offset change it detected [m] (0 where none:
        a detection stays until the monitor is reset).
    offset_z, bias_m
        Offset test statistic [1] and the window's mean sensor-space innovation [m].
    gain_t, gain_error
        Gain test t statistic [1] and the estimated gain error [1] of each sensor's
        hypothesis (0 where not excited).
    excitation_m_s2
        RMS of each sensor's gain signature per unit gain error over the window [m/s^2].
    excited
        Whether the motion excites each sensor's gain signature (else its gain is not judged).
    gain_fit_ratio
        Residual ratio of each hypothesis' fit [1] (1 where not excited; the suspect's is the
        smallest).
    candidates
        With a gain suspect, the suspect and the sensors this motion cannot tell it apart
        from (each with its own ``gain_error``; which of them fits best then means little);
        else empty.
    """

    ready: bool
    suspect: str | None
    kind: str | None
    offset_z: FloatArray
    bias_m: FloatArray
    gain_t: FloatArray
    gain_error: FloatArray
    excitation_m_s2: FloatArray
    offset_cusum: FloatArray
    offset_step_m: FloatArray
    excited: npt.NDArray[np.bool_]
    gain_fit_ratio: FloatArray
    candidates: tuple[str, ...] = ()

    @property
    def message(self) -> str:
        """One line: the suspect and its estimate, or what the window saw."""
        if self.suspect is None:
            return 'no calibration error seen' if self.ready else 'window not full'
        i = int(self.suspect[1:]) - 1 if self.suspect[1:].isdigit() else 0
        if self.offset_step_m[i] != 0.0 and self.kind == 'offset':
            step_um = 1e6 * self.offset_step_m[i]
            return f'{self.suspect}: offset changed by {step_um:+.2f} um (CUSUM)'
        if self.kind == 'gain' and len(self.candidates) > 1:
            group = sorted(self.candidates)
            each = ' or '.join(f'{n} {self.gain_error[int(n[1:]) - 1]:+.3f}' for n in group)
            return (
                f'{" or ".join(group)}: gain error {each} (|t| = {abs(self.gain_t[i]):.1f}; this '
                'motion does not tell them apart)'
            )
        if self.kind == 'gain':
            return (
                f'{self.suspect}: gain error {self.gain_error[i]:+.3f} (t = {self.gain_t[i]:.1f})'
            )
        bias_um = 1e6 * self.bias_m[i]
        return f'{self.suspect}: offset change {bias_um:+.2f} um (z = {self.offset_z[i]:.1f})'


def offset_pose(model: SensorModel, pose: FloatArray, sensor: int, gain: float) -> FloatArray:
    """The true pose whose readings solve to ``pose`` when ``sensor`` reads ``(1 + gain) d``.

    A gain error on a sensor at its operating reading ``d0`` is also an offset ``gain d0``:
    at the 10 mm standoff, 5 % is 500 um, which moves and turns the platen the controller
    holds at ``pose`` (Newton's method on ``SensorModel``)."""
    target = model.readings(pose)
    scale = np.ones(AXES)
    scale[sensor] += gain
    true_pose = np.array(pose, dtype=np.float64)
    for _ in range(20):
        readings, jacobian = model.readings_and_jacobian(true_pose)
        step = np.linalg.solve(scale[:, None] * jacobian, scale * readings - target)
        true_pose -= step
        if np.max(np.abs(step)) < 1e-15:
            break
    return true_pose


def gain_signatures(
    stage: Stage, model: SensorModel, pose: FloatArray, step: float = SIGNATURE_STEP
) -> FloatArray:
    """Per sensor ``i`` the map ``A_i`` (6, 6) from the solved pose's acceleration to the
    sensor-space acceleration ``J M^-1 D`` the model does not explain, per unit gain error of
    sensor ``i`` alone; shape (6, 6, 6).

    With the gain error ``g`` the platen the controller holds at ``pose`` is at the offset
    pose ``X_t`` (:func:`offset_pose`) and moves by ``K dX`` for a solved motion ``dX``,
    ``K = J_g(X_t)^-1 J(pose)`` (``J_g`` the Jacobian with row ``i`` scaled by ``1 + g``).
    The model (eq. 5-13 at ``pose``) explains the force ``M K ddX`` with the input matrix
    ``B_u(pose)`` (eq. 10) while the coils act with ``B_u(X_t)``, so the force it does not
    explain is ``D = M (I - K) ddX + (B_u(X_t) - B_u(pose)) B_u(pose)^-1 M K ddX``. The first
    term is the sensor's own scaled motion (``e_i g dd(u_i)`` in sensor space); the second is
    the coils' force at the turned platen, the larger one for s4 and s5 in a y sine (their
    500 um offset turns the platen 8 mrad in yaw). Linear in ``g`` by a central difference of
    ``step``. The damping and stiffness terms are left out: in a sine the position term
    cannot be told from the acceleration term, and the lab plant's own velocity-proportional
    mismatch in the healthy runs is as large as what the damping term would add."""
    _, jacobian = model.readings_and_jacobian(pose)
    inertia = np.asarray(stage.mass_matrix, dtype=np.float64)
    nominal = input_matrix(stage, pose)
    signatures = np.empty((AXES, AXES, AXES))
    for i in range(AXES):
        maps = []
        for gain in (step, -step):
            true_pose = offset_pose(model, pose, i, gain)
            _, scaled = model.readings_and_jacobian(true_pose)
            scaled[i] *= 1.0 + gain
            motion = np.linalg.solve(scaled, jacobian)
            coils = (input_matrix(stage, true_pose) - nominal) @ np.linalg.solve(nominal, inertia)
            force = inertia @ (np.eye(AXES) - motion) + coils @ motion
            maps.append(jacobian @ np.linalg.solve(inertia, force))
        signatures[i] = (maps[0] - maps[1]) / (2.0 * step)
    return signatures


def signature_fit(
    unexplained: FloatArray, signatures: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Each hypothesis ``unexplained = g_i s_i`` fitted alone, over all rows at once.

    Parameters
    ----------
    unexplained
        The observed sensor-space acceleration the model does not explain, (blocks, 6).
    signatures
        Per hypothesis its signature per unit gain error, (6, blocks, 6).

    Returns
    -------
    gain, t, ratio, cosine
        Per hypothesis the least-squares ``g_i``, its t statistic (from the fit's residual),
        the residual ratio ``|r - g_i s_i|^2 / |r|^2`` (1 where its signature is zero), and
        the (6, 6) ``|cos|`` between the signatures (1: this motion cannot tell them apart).
        The columns are centred and each row weighted by the inverse RMS of ``unexplained``
        there (the z sensors' rows are the noisier).
    """
    blocks = unexplained.shape[0]
    centred = unexplained - unexplained.mean(axis=0)
    spread = np.sqrt(np.mean(centred**2, axis=0))
    weight = 1.0 / np.where(spread > 0.0, spread, 1.0)
    observed = (centred * weight).ravel()
    shapes = signatures - signatures.mean(axis=1, keepdims=True)
    shapes = (shapes * weight).reshape(AXES, -1)
    power = np.einsum('ij,ij->i', shapes, shapes)
    safe = np.where(power > 0.0, power, 1.0)
    gain = np.where(power > 0.0, shapes @ observed / safe, 0.0)
    total = max(float(observed @ observed), 1e-300)
    residual = np.maximum(total - gain**2 * power, 0.0)  # |observed - gain shape|^2
    ratio = np.where(power > 0.0, residual / total, 1.0)
    spread_g = np.sqrt(residual / max(blocks * AXES - 1, 1) / safe)
    t = np.where(spread_g > 0.0, gain / np.where(spread_g > 0.0, spread_g, 1.0), 0.0)
    norms = np.sqrt(safe)
    cosine = np.abs(shapes @ shapes.T) / np.outer(norms, norms)
    return gain, t, ratio, cosine


def gain_suspects(
    gain: FloatArray,
    t: FloatArray,
    ratio: FloatArray,
    cosine: FloatArray,
    threshold: float,
    tolerance: float,
) -> tuple[int, ...]:
    """The sensors a gain warning names (:func:`signature_fit`'s outputs): the best-fitting
    (smallest residual ratio) of those with ``|t| > threshold`` and ``|gain| > tolerance``,
    then the others that pass whose signatures are collinear with its own (``|cos| >=
    INDISTINGUISHABLE_COS``: this motion cannot tell them apart); empty when none passes."""
    flag = (np.abs(t) > threshold) & (np.abs(gain) > tolerance)
    if not np.any(flag):
        return ()
    best = int(np.argmin(np.where(flag, ratio, np.inf)))
    alike = flag & (cosine[best] >= INDISTINGUISHABLE_COS)
    alike[best] = False
    return (best, *(int(j) for j in np.flatnonzero(alike)))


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
