"""Adaptation cases: does the ASMC's adaptation (eq. 21-24) beat fixed-gain laws on plant changes?

Each run is one batch closed loop (no ROS), as ``bench_baselines``: the simulator on its
default plant (``lab``), default sensor noise, seed fixed, levitated at the operating pose with
the equilibrium currents, the pose estimator and the controller at 1 kHz. At ``CHANGE_S`` the
plant changes during the run (``SimConfig.plant_changes``, :mod:`positioner_sim.schedule`); the
controller keeps the nominal model. The cases (:data:`CASES`):

* a payload of +30 % of the platen's mass and inertia placed in one period, while holding the
  operating pose and during the Y sine (1 mm amplitude, 0.25 Hz, as the robustness table);
* every coil's k_u drifting by -20 % over a minute (a linear ramp of 60 s, not compressed),
  during the Y sine;
* the fluid's viscous damping doubling, as a step and as a 10 s ramp, during the Y sine.

The laws (:data:`LAWS`), each with the defaults tuned to the same hold noise
(docs/control.md, Baselines): ``asmc`` (defaults), ``asmc_no_laws`` (the same with
Gamma_1 = Gamma_2 = Gamma_3 = 0: only W_c adapts), ``asmc_raised`` (Gamma_1..3 raised and
the Sigmas lowered by :data:`RAISED_SCALES`, picked by ``python -m bench.bench_adaptation
sweep``), ``pid_aw`` and
``lqg`` (its model with the lab plant's one period of actuation delay).

Metrics from the true pose minus the setpoint, per axis (x, y, z [um], psi, phi, theta
[urad]): RMS over ``[SETTLE_S, CHANGE_S)`` (before), the peak |error| from ``CHANGE_S`` to the
end (the transient), its integral (IAE), the recovery time (to the last |error| above
``RECOVERY_BAND``), the settling time (from ``CHANGE_S`` until the error, smoothed over
``SMOOTH_S``, stays within ``SETTLE_BAND`` x the larger of the before-RMS and the after-RMS
of its axis: the changed plant may hold less quietly; nan: not within the run) and the RMS
over the last ``TAIL_S`` (after).

``python -m bench adaptation`` gives the rows; ``python -m bench.bench_adaptation`` prints the
Markdown tables of docs/control.md, ``... sweep`` the raised-gain sweep.
"""

from __future__ import annotations

import copy
import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_description import Stage, load_stage

FloatArray = npt.NDArray[np.float64]

RATE_HZ = 1000.0
SEED = 1
SETTLE_S = 2.0
CHANGE_S = 4.0
AFTER_S = 3.0
TAIL_S = 1.0
SMOOTH_S = 0.05
SETTLE_BAND = 2.0
RECOVERY_BAND = 10.0
"""|error| [um, urad] the recovery time is measured to (the payload lands the platen on its
stops: 2 mm)."""
SINE_AMPLITUDE_M = 1e-3
SINE_FREQUENCY_HZ = 0.25
RAISED_SCALES = (1.0e2, 1.0e2)
"""(Gamma_1 and Gamma_2, Gamma_3) of ``asmc_raised`` over the defaults, each Sigma divided
alike (:func:`_scaled_gammas`): from the sweep (:func:`sweep`, docs/control.md), a factor 20
below the Gamma_1,2 that diverge while holding (2000x) and 3 below the Gamma_3 that leaves the
payload's platen on its stops (300x)."""
AXES = ('x', 'y', 'z', 'psi', 'phi', 'theta')
UNITS = ('um', 'um', 'um', 'urad', 'urad', 'urad')
FIXED_GAIN = ('pid_aw', 'lqg')
ADAPTIVE = ('asmc', 'asmc_raised')
TARGET_RATIO = 2.0
"""The project's target: adaptive transient >= 2x smaller than the best fixed-gain law's."""


@dataclass(frozen=True)
class Case:
    """One plant change: trajectory ('hold' or 'y_sine'), the changes, the run's length [s]."""

    name: str
    trajectory: str
    changes: tuple[tuple[str, float, float], ...]
    """(parameter, factor, ramp_s) of each :class:`positioner_sim.PlantChange` at CHANGE_S."""
    after_s: float
    axis: int
    """The axis the target is judged on (the one the change moves most)."""


PAYLOAD_AFTER_S = 6.0
CASES = (
    Case('payload +30 %, hold', 'hold', (('mass', 1.3, 0.0),), PAYLOAD_AFTER_S, 2),
    Case('payload +30 %, y sine', 'y_sine', (('mass', 1.3, 0.0),), PAYLOAD_AFTER_S, 2),
    Case('payload +30 % over 1 s, hold', 'hold', (('mass', 1.3, 1.0),), PAYLOAD_AFTER_S, 2),
    Case('k_u -20 % over 60 s, y sine', 'y_sine', (('k_u', 0.8, 60.0),), 60.0 + 1.0, 1),
    Case('damping x2 step, y sine', 'y_sine', (('viscous_damping', 2.0, 0.0),), AFTER_S, 1),
    Case('damping x2 over 10 s, y sine', 'y_sine', (('viscous_damping', 2.0, 10.0),), 11.0, 1),
)


Scales = tuple[float, float]


def _scaled_gammas(scales: Scales) -> ControllerConfig:
    """Gamma_1, Gamma_2 x ``scales[0]``, Gamma_3 x ``scales[1]``, each Sigma divided by its
    scale: the leak's rate Gamma Sigma stays the default's, and so does explicit Euler's keep
    factor ``1 - dt Gamma Sigma`` (with the default Sigma it leaves (-1, 1) beyond 1000x)."""
    d = ControllerConfig()
    a_bd, bu = scales
    return d.replaced(
        gamma_a=tuple(a_bd * v for v in d.gamma_a),
        gamma_bd=tuple(a_bd * v for v in d.gamma_bd),
        gamma_bu=tuple(bu * v for v in d.gamma_bu),
        sigma_a=tuple(v / a_bd if a_bd else v for v in d.sigma_a),
        sigma_bd=tuple(v / a_bd if a_bd else v for v in d.sigma_bd),
        sigma_bu=tuple(v / bu if bu else v for v in d.sigma_bu),
    )


def law_config(law: str, raised: Scales = RAISED_SCALES) -> tuple[str, ControllerConfig]:
    """The controller kind and config of ``law`` (module docstring)."""
    if law == 'asmc':
        return 'asmc', ControllerConfig()
    if law == 'asmc_no_laws':
        return 'asmc', _scaled_gammas((0.0, 0.0))
    if law == 'asmc_raised':
        return 'asmc', _scaled_gammas(raised)
    if law == 'lqg':
        return 'lqg', ControllerConfig().replaced(lqg_delay_samples=1)
    if law == 'pid_aw':
        return 'pid_aw', ControllerConfig()
    raise ValueError(f'unknown law {law!r}')


LAWS = ('asmc', 'asmc_no_laws', 'asmc_raised', 'pid_aw', 'lqg')


@dataclass(frozen=True)
class Result:
    """Per axis (6,) in um / urad (times in s): RMS before, peak after, settling, recovery
    (last |error| > RECOVERY_BAND), integrated |error| after [um s, urad s], RMS after."""

    case: str
    law: str
    rms_before: FloatArray
    peak_after: FloatArray
    settling_s: FloatArray
    recovery_s: FloatArray
    iae_after: FloatArray
    rms_after: FloatArray


def _setpoints(stage: Stage, trajectory: str, steps: int) -> FloatArray:
    """(steps + 1, 3, 6): pose, velocity, acceleration at each sample time."""
    out = np.zeros((steps + 1, 3, 6))
    out[:, 0, :] = stage.operating_pose
    if trajectory == 'y_sine':
        t = np.arange(steps + 1) / RATE_HZ
        omega = 2.0 * math.pi * SINE_FREQUENCY_HZ
        out[:, 0, 1] += SINE_AMPLITUDE_M * np.sin(omega * t)
        out[:, 1, 1] = SINE_AMPLITUDE_M * omega * np.cos(omega * t)
        out[:, 2, 1] = -SINE_AMPLITUDE_M * omega**2 * np.sin(omega * t)
    return out


def errors(
    stage: Stage, case: Case, kind: str, config: ControllerConfig, estimator: Any
) -> FloatArray:
    """True pose - setpoint (steps, 6) [m, rad] of one run of ``case`` (module docstring)."""
    from positioner_sim import PlantChange, SimConfig, Simulator, equilibrium_currents

    pose = np.array(stage.operating_pose)
    changes = tuple(
        PlantChange(parameter, factor, CHANGE_S, ramp) for parameter, factor, ramp in case.changes
    )
    sim = Simulator(
        stage,
        SimConfig(
            rate_hz=RATE_HZ,
            seed=SEED,
            initial_pose=tuple(pose),
            initial_currents=tuple(equilibrium_currents(stage, pose)),
            plant_changes=changes,
        ),
    )
    controller = make_controller(kind, stage, config, 1.0 / RATE_HZ)
    steps = int(round((CHANGE_S + case.after_s) * RATE_HZ))
    targets = _setpoints(stage, case.trajectory, steps)
    out = np.empty((steps, 6))
    sample = sim.sample()
    for k in range(steps):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        target = SetpointSample(targets[k, 0], targets[k, 1], targets[k, 2])
        command = controller.step(est.pose, est.velocity, target, est.valid)
        sample = sim.step(command.currents)
        out[k] = sim.true_pose - targets[k + 1, 0]
    return out


def settling_time(error: FloatArray, band: float) -> float:
    """Seconds from the first sample until the smoothed ``error`` stays within ``band``.

    ``error`` (n,) starts at the change; smoothing: a moving mean over ``SMOOTH_S``. nan if the
    last smoothed sample is outside the band.
    """
    width = max(1, int(round(SMOOTH_S * RATE_HZ)))
    smooth = np.convolve(error, np.ones(width) / width, mode='valid')
    outside = np.flatnonzero(np.abs(smooth) > band)
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(smooth) - 1:
        return math.nan
    return float(outside[-1] + width) / RATE_HZ


def measure(stage: Stage, case: Case, law: str, estimator: Any, scales: Scales) -> Result:
    """One run's metrics (module docstring)."""
    kind, config = law_config(law, scales)
    e = errors(stage, case, kind, config, copy.deepcopy(estimator)) * 1e6
    first, change = int(SETTLE_S * RATE_HZ), int(CHANGE_S * RATE_HZ)
    before, after = e[first:change], e[change:]
    rms_before = np.sqrt(np.mean(before**2, axis=0))
    rms_after = np.sqrt(np.mean(e[-int(TAIL_S * RATE_HZ) :] ** 2, axis=0))
    band = SETTLE_BAND * np.maximum(rms_before, rms_after)
    return Result(
        case=case.name,
        law=law,
        rms_before=rms_before,
        peak_after=np.max(np.abs(after), axis=0),
        settling_s=np.array([settling_time(after[:, i], band[i]) for i in range(6)]),
        recovery_s=np.array([_last_outside(after[:, i], RECOVERY_BAND) for i in range(6)]),
        iae_after=np.sum(np.abs(after), axis=0) / RATE_HZ,
        rms_after=rms_after,
    )


def _last_outside(error: FloatArray, band: float) -> float:
    """Seconds from the first sample to the end of the last sample with |error| > band."""
    outside = np.flatnonzero(np.abs(error) > band)
    return 0.0 if len(outside) == 0 else float(outside[-1] + 1) / RATE_HZ


def results(
    laws: tuple[str, ...] = LAWS, cases: tuple[Case, ...] = CASES, scales: Scales = RAISED_SCALES
) -> list[Result]:
    """Every law on every case."""
    from positioner_control.estimation import PoseEstimator

    stage = load_stage()
    estimator = PoseEstimator(stage)
    return [measure(stage, case, law, estimator, scales) for case in cases for law in laws]


def verdict(
    found: list[Result], case: Case, metric: str = 'peak_after'
) -> tuple[float, float, float]:
    """(best adaptive, best fixed-gain, their ratio) of ``metric`` on the case's axis."""
    mine = [r for r in found if r.case == case.name]
    adaptive = min(float(getattr(r, metric)[case.axis]) for r in mine if r.law in ADAPTIVE)
    fixed = min(float(getattr(r, metric)[case.axis]) for r in mine if r.law in FIXED_GAIN)
    return adaptive, fixed, fixed / adaptive


def _fmt(value: float) -> str:
    return '>run' if math.isnan(value) else f'{value:.2f}'


def markdown(found: list[Result]) -> str:
    """The tables of docs/control.md: the judged axis, then the peaks of every axis."""
    lines = [
        '| case | law | axis | RMS before | peak after | IAE after [unit s] | recovery [s] '
        '| settling [s] | RMS after |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for case in CASES:
        i = case.axis
        for r in (r for r in found if r.case == case.name):
            lines.append(
                f'| {case.name} | {r.law} | {AXES[i]} [{UNITS[i]}] | {r.rms_before[i]:.2f} | '
                f'{r.peak_after[i]:.2f} | {r.iae_after[i]:.3g} | {r.recovery_s[i]:.2f} | '
                f'{_fmt(r.settling_s[i])} | {r.rms_after[i]:.2f} |'
            )
    lines += [
        '',
        '| case | law | '
        + ' | '.join(f'{a} [{u}]' for a, u in zip(AXES, UNITS, strict=True))
        + ' |',
        '|---|---|' + '---|' * 6,
    ]
    for r in found:
        cells = ' | '.join(
            f'{r.rms_before[i]:.2f} / {r.peak_after[i]:.1f} / {r.rms_after[i]:.2f}'
            for i in range(6)
        )
        lines.append(f'| {r.case} | {r.law} | {cells} |')
    lines += [
        '',
        '| case | axis | peak: best adaptive / best fixed-gain (ratio) '
        '| IAE: best adaptive / best fixed-gain (ratio) |',
        '|---|---|---|---|',
    ]
    for case in CASES:
        cells = []
        for metric in ('peak_after', 'iae_after'):
            adaptive, fixed, ratio = verdict(found, case, metric)
            cells.append(f'{adaptive:.3g} / {fixed:.3g} ({ratio:.2f}x)')
        lines.append(f'| {case.name} | {AXES[case.axis]} | {cells[0]} | {cells[1]} |')
    return '\n'.join(lines)


def run() -> list[dict[str, Any]]:
    """The benchmark rows: per case and law the judged axis' metrics, per case the verdict."""
    found = results()
    rows: list[dict[str, Any]] = []
    for case in CASES:
        i = case.axis
        for r in (r for r in found if r.case == case.name):
            rows.append(
                {
                    'name': f'{case.name}, {r.law}: {AXES[i]} RMS before / peak after / RMS after',
                    'value': f'{r.rms_before[i]:.2f} / {r.peak_after[i]:.2f} / '
                    f'{r.rms_after[i]:.2f}',
                    'unit': UNITS[i],
                    'target': '',
                    'note': f'settling {_fmt(r.settling_s[i])} s; peaks x y z psi phi theta '
                    + ' '.join(f'{v:.1f}' for v in r.peak_after)
                    + f'; lab plant, seed {SEED}',
                }
            )
        for metric, label in (('peak_after', 'peak'), ('iae_after', 'IAE')):
            adaptive, fixed, ratio = verdict(found, case, metric)
            rows.append(
                {
                    'name': f'{case.name}: best fixed-gain / best adaptive {label} ({AXES[i]})',
                    'value': round(ratio, 2),
                    'unit': '1',
                    'target': f'>= {TARGET_RATIO:g}'
                    if case.name.startswith(('payload', 'k_u'))
                    else '',
                    'note': f'adaptive {adaptive:.3g}, fixed-gain {fixed:.3g} '
                    f'{UNITS[i]}{" s" if metric == "iae_after" else ""} '
                    f'({"/".join(ADAPTIVE)} vs {"/".join(FIXED_GAIN)})',
                }
            )
    return rows


SWEEP: tuple[Scales, ...] = (
    (0.0, 0.0),
    (1.0, 1.0),
    (1e2, 1e2),
    (1e3, 1.0),
    (2e3, 1.0),
    (3e3, 1.0),
    (1.0, 1e2),
    (1.0, 2e2),
    (1.0, 3e2),
    (1.0, 1e3),
)
"""(Gamma_1 and Gamma_2, Gamma_3) scales of :func:`sweep`."""


def sweep(scales: tuple[Scales, ...] = SWEEP) -> str:
    """ASMC with Gamma_1..3 scaled on every case: judged axis' RMS before / peak / IAE."""
    from positioner_control.estimation import PoseEstimator

    stage = load_stage()
    estimator = PoseEstimator(stage)
    lines = ['| Gamma_1,2 / Gamma_3 scale | ' + ' | '.join(c.name for c in CASES) + ' |']
    lines.append('|---|' + '---|' * len(CASES))
    for scale in scales:
        cells = []
        for case in CASES:
            try:
                r = measure(stage, case, 'asmc_raised', estimator, scale)
                i = case.axis
                cells.append(
                    f'{r.rms_before[i]:.2f} / {r.peak_after[i]:.3g} / {r.iae_after[i]:.3g}'
                )
            except Exception as error:  # a diverging run is a result of the sweep
                cells.append(f'failed: {type(error).__name__}')
        lines.append(f'| {scale[0]:g} / {scale[1]:g} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


if __name__ == '__main__':
    if sys.argv[1:] == ['sweep']:
        print(sweep())
    else:
        print(markdown(results()))
