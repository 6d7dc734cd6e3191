"""Run one experiment end to end: graph up, trajectory, bag, graph down, analysis, report.

``run_experiment(ExperimentRequest('z_ramp'))`` creates ``runs/<UTC time>-z_ramp/`` with
``bag/``, ``logs/`` (one log per process, ``parameters.yaml``), ``metrics.json``,
``report.md``, ``report.html``, ``plots/``, ``timeseries.csv``. Everything is checked before
anything starts (experiment / profile name, trajectory inside the travel and motion limits,
parameter syntax).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from positioner_bringup.errors import BringupError
from positioner_bringup.graph import GraphPlan, plan_graph
from positioner_bringup.graph_run import ProcessGraph
from positioner_bringup.processes import ParamValue

PAPER_EXPERIMENTS = ('z_ramp', 'y_sine', 'spiral')
VALIDATION_DT_S = 1e-3


class ExperimentError(BringupError):
    """An experiment cannot be run as asked (unknown name, bad trajectory, failed run)."""


@dataclass(frozen=True)
class TrajectoryChoice:
    """What the trajectory node is told, and how long it lasts."""

    name: str
    node_parameters: Mapping[str, ParamValue]
    duration_s: float
    description: str


def _split_profile_params(
    overrides: Mapping[str, ParamValue],
) -> tuple[dict[str, Any], dict[str, ParamValue]]:
    """Profile parameters (``param.*`` and the ``params`` mapping) vs other node parameters."""
    import yaml

    profile: dict[str, Any] = {}
    rest: dict[str, ParamValue] = {}
    for name, value in overrides.items():
        if name.startswith('param.'):
            profile[name[len('param.') :]] = value
        elif name == 'params':
            loaded = yaml.safe_load(str(value)) or {}
            if not isinstance(loaded, dict):
                raise ExperimentError(f'trajectory.params must be a mapping, got {value!r}')
            profile.update(loaded)
        else:
            rest[name] = value
    return profile, rest


def resolve_trajectory(
    name: str, overrides: Mapping[str, ParamValue] | None = None
) -> tuple[TrajectoryChoice, dict[str, ParamValue]]:
    """Build and validate the named experiment (preset) or profile before anything starts.

    Returns the choice and the remaining trajectory-node overrides.
    """
    from positioner_control.errors import ControlError
    from positioner_control.trajectory import (
        build_profile,
        experiment_presets,
        profile_names,
        validate_trajectory,
    )
    from positioner_description import DescriptionError, load_stage

    stage = load_stage()
    presets = experiment_presets()
    profile_params, rest = _split_profile_params(overrides or {})
    try:
        if name in presets:
            if profile_params:
                raise ExperimentError(
                    f'experiment {name!r} takes no profile parameters, got '
                    f'{", ".join(sorted(profile_params))}'
                )
            trajectory = presets[name].factory(stage)
            node: dict[str, ParamValue] = {'preset': name}
            description = presets[name].description
        elif name in profile_names():
            trajectory = build_profile(name, stage, **profile_params)
            node = {'profile': name, 'params': json.dumps(profile_params), 'preset': ''}
            description = f'profile {name} {json.dumps(profile_params)}'
        else:
            raise ExperimentError(
                f'unknown experiment or profile {name!r}; experiments: '
                f'{", ".join(presets)}; profiles: {", ".join(profile_names())}'
            )
        validate_trajectory(stage, trajectory, VALIDATION_DT_S, name=name)
    except (ControlError, DescriptionError, TypeError) as exc:
        raise ExperimentError(f'{name}: trajectory rejected before moving: {exc}') from exc
    return TrajectoryChoice(name, node, float(trajectory.duration_s), description), rest


@dataclass(frozen=True)
class ExperimentRequest:
    """What ``positioner run`` asks for (SI units)."""

    name: str
    controller: str = 'asmc'
    topology: str = 'processes'
    clock: str = 'lockstep'
    stage: str = 'sim'
    duration_s: float | None = None
    rate_hz: float | None = None
    """Driver stage loop rate [Hz] (None: ``graph.DRIVER_RATE_HZ``)."""
    seed: int = 0
    cpus: str = ''
    """``cpu_affinity`` of the stage, pose_estimator and controller ('' = unpinned)."""
    backend: str = 'sim'
    """Driver stage: the DAQ backend (``sim``, ``nidaqmx``, ...)."""
    calibration_file: str = ''
    """Driver stage: calibration YAML ('' = the sim backend's shipped one)."""
    record: bool = True
    """Run the recorder (its bag in ``bag/``)."""
    overrides: Mapping[str, Mapping[str, ParamValue]] = field(default_factory=dict)
    runs_dir: Path = Path('runs')
    run_dir: Path | None = None
    """Use this folder instead of a new ``runs_dir/<UTC time>-<name>/``."""


@dataclass(frozen=True)
class ExperimentResult:
    """One finished run."""

    run_dir: Path
    report: Path | None
    metrics: dict[str, Any]
    wall_s: float
    running_wall_s: float
    sim_s: float
    loop_rate_hz: float | None
    request: ExperimentRequest


def _git_commit() -> str:
    try:
        out = subprocess.run(
            ['git', 'rev-parse', '--short', 'HEAD'],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
        return out.stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


@dataclass(frozen=True)
class _Resolved:
    """A request's trajectory, the rest of its overrides and its duration, checked."""

    choice: TrajectoryChoice
    trajectory: Mapping[str, ParamValue]
    overrides: Mapping[str, Mapping[str, ParamValue]]
    duration_s: float


def _resolve(request: ExperimentRequest) -> _Resolved:
    overrides = {k: dict(v) for k, v in request.overrides.items()}
    choice, rest = resolve_trajectory(request.name, overrides.pop('trajectory', {}))
    duration = request.duration_s if request.duration_s is not None else choice.duration_s
    if not math.isfinite(duration) or duration <= 0:
        raise ExperimentError(f'{request.name} lasts {choice.duration_s} s; give --duration S')
    return _Resolved(choice, {**choice.node_parameters, **rest}, overrides, duration)


def _plan(
    request: ExperimentRequest,
    resolved: _Resolved,
    bag_dir: Path,
    log_dir: Path,
    custom: dict[str, str],
) -> GraphPlan:
    return plan_graph(
        trajectory=resolved.trajectory,
        duration_s=resolved.duration_s,
        bag_dir=bag_dir,
        log_dir=log_dir,
        controller=request.controller,
        topology=request.topology,
        clock=request.clock,
        stage=request.stage,
        seed=request.seed,
        description=f'{resolved.choice.description}; controller {request.controller}',
        custom_data=custom,
        overrides=resolved.overrides,
        record=request.record,
        rate_hz=request.rate_hz,
        cpus=request.cpus,
        backend=request.backend,
        calibration_file=request.calibration_file,
    )


def _custom_data(request: ExperimentRequest, resolved: _Resolved) -> dict[str, str]:
    """What the bag's metadata says about the run (``positioner analyze`` reads it)."""
    return {
        'experiment': request.name,
        'controller': request.controller,
        'topology': request.topology,
        'clock': request.clock,
        'stage': request.stage,
        'seed': str(request.seed),
        'duration_s': f'{resolved.duration_s:g}',
        'trajectory_duration_s': f'{resolved.choice.duration_s:g}',
        'trajectory': json.dumps(dict(resolved.choice.node_parameters)),
        'overrides': json.dumps(request.overrides),
        'git_commit': _git_commit(),
    }


def plan_run(request: ExperimentRequest, bag_dir: Path, log_dir: Path) -> GraphPlan:
    """The request's graph plan, recording into ``bag_dir``: what :func:`prepare` plans for a
    run folder, for a bag anywhere (the launch files, :mod:`positioner_bringup.launch_plan`)."""
    resolved = _resolve(request)
    return _plan(request, resolved, bag_dir, log_dir, _custom_data(request, resolved))


def check(request: ExperimentRequest) -> tuple[GraphPlan, TrajectoryChoice]:
    """Every check of :func:`prepare`, nothing created: the plan in a placeholder folder."""
    folder = request.run_dir or request.runs_dir / f'<UTC time>-{request.name}'
    plan, choice, _ = prepare(replace(request, run_dir=folder))  # given a folder, makes none
    return plan, choice


def describe_plan(plan: GraphPlan, choice: TrajectoryChoice) -> str:
    """What ``positioner run --check`` prints: the run, its nodes, their parameters."""
    import yaml

    head = (
        f'{choice.name} ({choice.description}): {plan.duration_s:g} s, {plan.clock}, '
        f'{plan.topology}; nodes {", ".join(plan.nodes)}; parameters (on top of config/):'
    )
    params = {k: dict(v) for k, v in plan.parameters.items()}
    body = yaml.safe_dump(params, sort_keys=False, default_flow_style=None, width=99)
    return head + '\n' + body.rstrip()


def prepare(request: ExperimentRequest) -> tuple[GraphPlan, TrajectoryChoice, Path]:
    """Check the request, create the run folder, plan the graph."""
    from positioner_analysis.outputs import make_run_dir

    resolved = _resolve(request)
    # every check before the run folder exists
    _plan(request, resolved, Path('unused'), Path('unused'), {})
    run_dir = request.run_dir or _new_run_dir(make_run_dir, request)
    plan = _plan(
        request, resolved, run_dir / 'bag', run_dir / 'logs', _custom_data(request, resolved)
    )
    return plan, resolved.choice, run_dir


def _new_run_dir(make: Callable[..., Path], request: ExperimentRequest) -> Path:
    for _ in range(3):
        try:
            return make(request.runs_dir, request.name)
        except BringupError:
            time.sleep(1.0)  # same second as another run of the same name
    return make(request.runs_dir, request.name)


def progress_printer(
    label: str, stream: Any = None, clock: str = 'sim time'
) -> Callable[[float, float], None]:
    """One updating line on a terminal, else a line every ~5 s (to stderr)."""
    out = stream or sys.stderr
    tty = bool(getattr(out, 'isatty', lambda: False)())
    last = [-math.inf]
    done = [False]

    def report(sim_s: float, duration_s: float) -> None:
        if done[0]:
            return
        now = time.monotonic()
        finished = sim_s >= duration_s
        text = f'{label}: t = {min(sim_s, duration_s):6.2f} / {duration_s:.2f} s ({clock})'
        if tty:
            out.write('\r' + text + ('\n' if finished else ''))
            out.flush()
        elif now - last[0] >= 5.0 or finished:
            last[0] = now
            print(text, file=out, flush=True)
        done[0] = finished

    return report


def run_experiment(
    request: ExperimentRequest, progress: Callable[[float, float], None] | None = None
) -> ExperimentResult:
    """Run the graph for the experiment, then analyse the bag and write the report."""
    t0 = time.monotonic()
    plan, choice, run_dir = prepare(request)
    graph = ProcessGraph(plan)
    started, failure = False, None
    try:
        graph.start()
        started = True
        running = graph.run(progress)
    except BringupError as error:
        failure = error
    finally:
        _stop_ignoring_interrupts(graph)  # the bag is closed after this
    if failure is not None:
        raise ExperimentError(_failed_run(run_dir, failure, started)) from failure
    rate = loop_rate_from_bag(run_dir / 'bag') or graph.loop_rate_hz()
    report, metrics = analyse(run_dir / 'bag', run_dir, request.name, request.controller)
    return ExperimentResult(
        run_dir, report, metrics, time.monotonic() - t0, running, graph.sim_time_s, rate, request
    )


def _failed_run(run_dir: Path, error: BringupError, started: bool) -> str:
    """Tidy the folder of a run that failed; the one-line message naming what is left.

    A bag without messages (the graph never ran) is removed; the logs stay. The message ends
    with the run folder unless it says where the logs are already.
    """
    import shutil

    from positioner_bag.errors import BagError
    from positioner_bag.reader import open_bag

    bag = run_dir / 'bag'
    try:
        empty = open_bag(bag).message_count == 0
    except BagError:
        empty = True  # nothing readable
    if bag.exists() and empty:
        shutil.rmtree(bag, ignore_errors=True)
    text = ' '.join(str(error).split())
    phase = 'run' if started else 'start'
    where = '' if str(run_dir) in text else f' (logs in {run_dir / "logs"})'
    left = '' if empty or not bag.exists() else f'; the partial bag is in {bag}'
    return f'{phase} failed: {text}{where}{left}'


def _stop_ignoring_interrupts(graph: ProcessGraph) -> None:
    """Stop every child; a second Ctrl-C must not leave the bag open or a child alive."""
    import signal

    old_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
    old_term = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        graph.stop()
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


def analyse(
    bag: Path, out_dir: Path, experiment: str = '', controller: str = ''
) -> tuple[Path, dict[str, Any]]:
    """``load_run`` + ``write_run_outputs`` into ``out_dir``; returns (report.md, metrics).

    The raw sensor samples are solved for the pose one by one (``raw_poses``, the estimator's
    solver without its filter): the report's ``raw`` source, as the paper measured.
    """
    from functools import partial

    from positioner_analysis import load_run
    from positioner_analysis.outputs import METRICS_FILE, write_run_outputs
    from positioner_control.estimation import raw_poses
    from positioner_description import load_stage

    solver = partial(raw_poses, load_stage())
    run = load_run(bag, experiment=experiment, controller=controller, raw_solver=solver)
    if run.t_s.size == 0:
        raise ExperimentError(
            f'{bag}: no readable /positioner/state messages to analyse'
            + (f' ({"; ".join(run.notes[:3])})' if run.notes else '')
        )
    name = experiment or run.experiment or 'generic'
    report = write_run_outputs(out_dir, run, name, controller or run.controller or 'unknown')
    metrics: dict[str, Any] = json.loads((out_dir / METRICS_FILE).read_text('utf8'))
    return report, metrics


def loop_rate_from_bag(bag: Path, topic: str = '/positioner/sensors') -> float | None:
    """Closed-loop samples per wall second: ``topic``'s count over its span of receive times.

    The recorder stamps on the wall clock, the messages carry sim time, so in lockstep this is
    the measured round-trip rate of the loop (None if it cannot be told).
    """
    from positioner_bag.errors import BagError
    from positioner_bag.reader import open_bag

    try:
        stamps = [m.stamp_ns for m in open_bag(bag).messages([topic], decode=False)]
    except BagError:
        return None
    if len(stamps) < 100:
        return None
    # skip the first and last 1 % (start-up matching, shutdown)
    k = len(stamps) // 100
    span_s = (stamps[-1 - k] - stamps[k]) * 1e-9
    return (len(stamps) - 1 - 2 * k) / span_s if span_s > 0 else None
