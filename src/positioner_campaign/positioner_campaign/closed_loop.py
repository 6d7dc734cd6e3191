"""One campaign run: the batch closed loop of the simulator, pose estimator and controller cores.

The same cores the nodes run (``Simulator.step``, the pose estimator's ``update`` and
``apply``, ``Controller.step``), called in the loop host's order at the sample rate, with no
ROS. The errors are the simulator's true pose minus the setpoint at each sample time, per
axis, in SI (m for x y z, rad for psi phi theta), over the experiment's window
``[settle_s, duration_s]``.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt

from positioner_campaign.spec import RunSpec
from positioner_control.control import ControllerConfig, SetpointSample, make_controller
from positioner_control.control.config import CONTROLLER_KINDS
from positioner_control.errors import ControlError
from positioner_control.estimation import (
    EstimatorConfig,
    ModelPoseEstimator,
    PoseEstimator,
    make_estimator,
)
from positioner_control.trajectory import AXES, build_profile, steady_sine
from positioner_description import Stage, load_stage
from positioner_sim import (
    SCHEDULE_PARAMETERS,
    Mismatch,
    PlantChange,
    SimConfig,
    SimError,
    Simulator,
    WrenchDisturbance,
    equilibrium_currents,
)

FloatArray = npt.NDArray[np.float64]

RATE_HZ = 1000.0
"""Sample (= control) rate of every run [Hz]."""

UNITS = ('m', 'm', 'm', 'rad', 'rad', 'rad')

METRICS: tuple[str, ...] = (
    *(f'{a}_rms_err_{u}' for a, u in zip(AXES, UNITS, strict=True)),
    *(f'{a}_max_err_{u}' for a, u in zip(AXES, UNITS, strict=True)),
    'xy_max_err_m',
    'coil_power_w',
    'max_current_a',
)
"""Metric columns of a run (SI): RMS and max |true pose - setpoint| per axis, the XY max error,
the mean coil power and the largest commanded |current|."""

LAB_OVERRIDES = (
    'actuation_delay_s',
    'floor_velocity_rms_m_s',
    'current_noise_rms_a',
    'force_ripple_fraction',
)
"""Run parameters passed to SimConfig as overrides of the plant profile's values."""

PRIMARY_METRIC = {'hold': 'xy_max_err_m', 'y_sine': 'y_rms_err_m'}
"""The error a report ranks each experiment by."""

_STAGE: list[Stage] = []
_ESTIMATOR: dict[tuple[int, EstimatorConfig], PoseEstimator | ModelPoseEstimator] = {}


def stage() -> Stage:
    """The shipped stage description, loaded once per process."""
    if not _STAGE:
        _STAGE.append(load_stage())
    return _STAGE[0]


def estimator_config(run: RunSpec) -> EstimatorConfig:
    """The default estimator, or the run's ``filter_corner_hz`` (kinematic) / ``model_corner_hz``
    (the input-aware 'model' filter, told the plant's actuation delay in whole periods) on
    every DOF when given and > 0."""
    config = EstimatorConfig()
    kinematic = float(run.param('filter_corner_hz', 0.0))
    if kinematic > 0.0:
        config = replace(config, filter_corner_hz=(kinematic,) * 6)
    model = float(run.param('model_corner_hz', 0.0))
    if model > 0.0:
        from positioner_sim.config import PROFILES

        delay_s = run.param('actuation_delay_s', -1.0)
        periods = (
            float(delay_s) * RATE_HZ
            if float(delay_s) >= 0.0
            else PROFILES[run.plant_profile].actuation_delay_periods
        )
        config = replace(
            config,
            filter='model',
            model_corner_hz=(model,) * 6,
            model_delay_periods=int(round(periods)),
        )
    return config


def fresh_estimator(
    plant: Stage, config: EstimatorConfig | None = None
) -> PoseEstimator | ModelPoseEstimator:
    """A new pose estimator of ``plant``: a deep copy of one built once per process and config
    (its steady-state filter gains take seconds to solve), in the state of a freshly built one."""
    config = config if config is not None else EstimatorConfig()
    key = (id(plant), config)
    built = _ESTIMATOR.get(key)
    if built is None or built.stage is not plant:
        if len(_ESTIMATOR) >= 8:
            _ESTIMATOR.clear()
        built = _ESTIMATOR[key] = make_estimator(plant, config)
    return copy.deepcopy(built)


def controller_config(run: RunSpec) -> ControllerConfig:
    """The default gains with the run's ``gain.<field>`` / ``gain.<field>.<axis>`` applied."""
    config = ControllerConfig()
    vectors: dict[str, list[float]] = {}
    for name, value in sorted(run.params, key=lambda item: item[0].count('.')):
        parts = name.split('.')
        if parts[0] != 'gain':
            continue
        vector = vectors.setdefault(parts[1], list(getattr(config, parts[1])))
        if len(parts) == 2:
            vector[:] = [float(value)] * 6
        else:
            vector[AXES.index(parts[2])] = float(value)
    return config.replaced(**{k: tuple(v) for k, v in vectors.items()})


def sim_config(run: RunSpec, plant: Stage) -> SimConfig:
    """The simulator of the run: levitated at the operating pose with the plant's equilibrium
    currents, its mismatch, noise, latency, disturbance, plant changes during the run
    (``change_<parameter>_factor`` from ``change_start_s`` over ``change_ramp_s``), plant
    profile and overrides."""
    mismatch = Mismatch(
        mass_scale=float(run.param('mass_scale', 1.0)),
        damping_scale=float(run.param('damping_scale', 1.0)),
        k_u_scale=float(run.param('k_u_scale', 1.0)),
    )
    force = [float(run.param(f'disturbance_f{a}_n', 0.0)) for a in 'xyz']
    disturbances = (WrenchDisturbance('constant', (*force, 0.0, 0.0, 0.0)),) if any(force) else ()
    noise = run.param('noise_rms_m', math.nan)
    pose = np.array(plant.operating_pose)
    lab = {
        name: float(dict(run.params)[name]) for name in LAB_OVERRIDES if name in dict(run.params)
    }
    start_s = float(run.param('change_start_s', 0.0))
    ramp_s = float(run.param('change_ramp_s', 0.0))
    changes = tuple(
        PlantChange(name, float(run.param(f'change_{name}_factor', 1.0)), start_s, ramp_s)
        for name in SCHEDULE_PARAMETERS
        if f'change_{name}_factor' in dict(run.params)
    )
    return SimConfig(
        rate_hz=RATE_HZ,
        seed=run.sim_seed,
        noise_rms_m=None if math.isnan(noise) else float(noise),
        latency_samples=int(round(float(run.param('delay_s', 0.0)) * RATE_HZ)),
        initial_pose=tuple(pose),
        initial_currents=tuple(equilibrium_currents(plant, pose, mismatch)),
        disturbances=disturbances,
        mismatch=mismatch,
        plant_changes=changes,
        plant_profile=run.plant_profile,
        **lab,  # type: ignore[arg-type]
    )


def setpoints(run: RunSpec, plant: Stage) -> list[SetpointSample]:
    """The setpoint of every sample time ``k / RATE_HZ``, k = 0 .. steps."""
    steps = int(round(run.experiment.option('duration_s') * RATE_HZ))
    times = np.arange(steps + 1) / RATE_HZ
    if run.experiment.name == 'hold':
        rest = SetpointSample.at_rest(plant.operating_pose)
        return [rest] * (steps + 1)
    frequency = run.experiment.option('frequency_hz')
    fade = run.experiment.option('fade_s')
    if fade > 0.0:
        cycles = max(run.experiment.option('duration_s') - 2.0 * fade, 1e-9) * frequency
        wave = build_profile(
            'sine',
            plant,
            axis='y',
            amplitude_m=run.experiment.option('amplitude_m'),
            frequency_hz=frequency,
            cycles=cycles,
            fade_s=fade,
        )
        return [wave.sample(float(t)) for t in times]
    amplitude = run.experiment.option('amplitude_m')
    center = plant.operating_pose
    return [steady_sine(center, 1, amplitude, frequency, float(t)) for t in times]


def closed_loop(run: RunSpec) -> dict[str, float]:
    """Run ``run`` and return its :data:`METRICS`; raises the cores' errors."""
    plant = stage()
    sim = Simulator(plant, sim_config(run, plant))
    estimator = fresh_estimator(plant, estimator_config(run))
    controller = make_controller(run.controller, plant, controller_config(run), 1.0 / RATE_HZ)
    targets = setpoints(run, plant)
    steps = len(targets) - 1
    errors = np.empty((steps, 6))
    power = np.empty(steps)
    peak = np.empty(steps)
    sample = sim.sample()
    for k in range(steps):
        est = estimator.update(sample.distance, sample.status, sample.time_s)
        out = controller.step(est.pose, est.velocity, targets[k], est.valid)
        estimator.apply(out.currents)  # the 'model' filter's input; the kinematic ignores it
        sample = sim.step(out.currents)
        errors[k] = sim.true_pose - targets[k + 1].pose
        power[k] = out.coil_power_w
        peak[k] = np.max(np.abs(out.currents))
    first = int(round(run.experiment.option('settle_s') * RATE_HZ))
    return metrics(errors[first:], power[first:], peak[first:])


def metrics(errors: FloatArray, power: FloatArray, peak: FloatArray) -> dict[str, float]:
    """:data:`METRICS` of the errors (n, 6), coil powers (n,) and peak currents (n,)."""
    rms = np.sqrt(np.mean(errors**2, axis=0))
    top = np.max(np.abs(errors), axis=0)
    values = [*rms, *top, float(np.max(np.abs(errors[:, :2]))), np.mean(power), np.max(peak)]
    return {name: float(v) for name, v in zip(METRICS, values, strict=True)}


RUN_ERRORS = (ControlError, SimError, FloatingPointError, np.linalg.LinAlgError)
"""Errors that fail one run (recorded in its row) rather than the campaign."""


def run_row(run: RunSpec) -> dict[str, Any]:
    """The result row of ``run``: identity, parameters, metrics (NaN and the error if failed)."""
    row: dict[str, Any] = {
        'run_id': run.run_id,
        'experiment': run.experiment.name,
        'controller': run.controller,
        'sample': run.sample,
        'sim_seed': run.sim_seed,
        **{f'p.{name}': float(value) for name, value in run.params},
    }
    try:
        values = closed_loop(run)
        row.update(values, status='ok', error='')
        if not all(math.isfinite(v) for v in values.values()):
            row.update(status='diverged')
    except RUN_ERRORS as error:
        row.update(dict.fromkeys(METRICS, math.nan), status='failed', error=str(error)[:500])
    return row


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel of a run: a few steps of each law."""
    from positioner_campaign.spec import Experiment

    for kind in CONTROLLER_KINDS:
        experiment = Experiment('hold', (('duration_s', 0.003), ('settle_s', 0.0)))
        closed_loop(RunSpec(0, experiment, kind, 0, 0, ()))
