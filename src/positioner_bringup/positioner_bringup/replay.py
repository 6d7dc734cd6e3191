"""``positioner replay BAG``: a recorded sensor stream drives pose_estimator + controller.

The player publishes the bag's ``/positioner/sensors`` and ``/positioner/setpoint`` in
lockstep (each sample waits for the controller's answer); the recorder records the fresh
estimator and controller outputs into ``runs/<UTC time>-replay-<experiment>/bag``, which is
then analysed like any run. No simulator: the recorded stream is the plant.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import yaml

from positioner_bringup.errors import BringupError
from positioner_bringup.experiment import analyse
from positioner_bringup.graph import NODES, GraphError
from positioner_bringup.processes import NodeProcess, ParamValue

REPLAYED = ('/positioner/sensors', '/positioner/setpoint')
RECORDED = (
    '/positioner/sensors',
    '/positioner/setpoint',
    '/positioner/state',
    '/positioner/coil_currents',
    '/positioner/controller/status',
)
# Every connection of the chain, as (process, topic, 'publisher' | 'subscriber', how many)
# that process must report matched before the first sample: DDS matches the two sides of a
# connection separately, and a sample sent before the receiving side has matched is lost
# (volatile topics). The player checks its own side itself (``wait_for_subscribers``).
MATCHES = (
    ('pose_estimator', '/positioner/sensors', 'publisher', 1),
    ('pose_estimator', '/positioner/state', 'subscriber', 2),  # controller, recorder
    ('controller', '/positioner/state', 'publisher', 1),
    ('controller', '/positioner/setpoint', 'publisher', 1),
    ('controller', '/positioner/coil_currents', 'subscriber', 2),  # player, recorder
    ('controller', '/positioner/controller/status', 'subscriber', 1),
    *(('recorder', topic, 'publisher', 1) for topic in RECORDED),
)


def replay(
    bag: Path,
    controller: str | None,
    overrides: Mapping[str, Mapping[str, ParamValue]],
    runs_dir: Path,
    progress: Callable[[float, float], None] | None = None,
    timeout_s: float = 1800.0,
) -> Path:
    """Replay ``bag``; return the new run folder (bag, report, metrics)."""
    from positioner_analysis.outputs import make_run_dir
    from positioner_bag.errors import BagError
    from positioner_bag.reader import open_bag

    try:
        source = open_bag(bag)
    except BagError as exc:
        raise BringupError(f'cannot replay {bag}: {exc}') from exc
    sensors = source.topics.get('/positioner/sensors')
    if sensors is None or not sensors.message_count:
        raise BringupError(f'cannot replay {bag}: it has no /positioner/sensors messages')
    experiment = source.custom_data.get('experiment', '') or 'generic'
    kind = controller or source.custom_data.get('controller', '') or 'asmc'
    extra = set(overrides) - {'pose_estimator', 'controller'}
    if extra:
        raise GraphError(
            f'replay takes --param only for pose_estimator, controller; got '
            f'{", ".join(sorted(extra))}'
        )
    checked = _checked(overrides)  # before the run folder exists
    run_dir = make_run_dir(runs_dir, f'replay-{experiment}')
    logs = run_dir / 'logs'
    logs.mkdir(parents=True)
    params = {
        'recorder': {
            'output': str(run_dir / 'bag'),
            'topics': list(RECORDED),
            'description': f'replay of {bag} ({experiment}) with {kind}',
            'custom_data': [
                f'experiment={experiment}',
                f'controller={kind}',
                f'replay_of={Path(bag).resolve()}',
                f'overrides={json.dumps(overrides)}',
            ],
        },
        'controller': {'controller': kind, **checked.get('controller', {})},
        'pose_estimator': {**checked.get('pose_estimator', {})},
        'player': {
            'bag': str(Path(bag).resolve()),
            'mode': 'lockstep',
            'topics': list(REPLAYED),
            'wait_for_subscribers': 2,
            'wait_timeout_s': 120.0,
            'start_file': str(logs / 'start'),
            # lockstep: a loaded machine may stall a node for a while; waiting beats skipping
            'answer_timeout_s': 10.0,
        },
    }
    overrides_file = logs / 'parameters.yaml'
    overrides_file.write_text(
        yaml.safe_dump(
            {k: {'ros__parameters': v} for k, v in params.items() if v}, sort_keys=False
        ),
        'utf8',
    )
    procs = {
        key: NodeProcess(
            NODES[key].package,
            NODES[key].executable,
            label=key,
            params_files=[NODES[key].params_path, overrides_file],
            log_dir=logs,
        )
        for key in ('recorder', 'controller', 'pose_estimator', 'player')
    }
    total = sensors.message_count
    try:
        for key in ('recorder', 'controller', 'pose_estimator'):
            procs[key].start().wait_for_log('ready', timeout_s=60.0)
        procs['player'].start().wait_for_log('ready', timeout_s=60.0)
        # nothing is lost at the start: every connection is matched on both sides first
        for key, topic, kind, count in MATCHES:
            procs[key].wait_for_matches(topic, kind, count, timeout_s=60.0)
        (logs / 'start').touch()
        _wait_player(procs['player'], total, progress, timeout_s)
    finally:
        for key in ('player', 'controller', 'pose_estimator', 'recorder'):
            if procs[key].returncode is not None or procs[key].is_running():
                procs[key].stop(sigint_timeout_s=10.0)
    analyse(run_dir / 'bag', run_dir, experiment, kind)
    return run_dir


def _wait_player(
    player: NodeProcess,
    total: int,
    progress: Callable[[float, float], None] | None,
    timeout_s: float,
) -> None:
    end = time.monotonic() + timeout_s
    while player.is_running():
        if time.monotonic() > end:
            raise GraphError(f'replay did not finish within {timeout_s:g} s')
        time.sleep(0.5)
    if player.returncode != 0 or 'player: done' not in player.log_text():
        raise GraphError(f'player failed ({player.returncode}):\n{player.log_tail(10)}')
    if progress is not None:
        progress(float(total), float(total))


def _checked(
    overrides: Mapping[str, Mapping[str, ParamValue]],
) -> dict[str, dict[str, ParamValue]]:
    """The ``--param`` values as the nodes declare them, or one :class:`GraphError` line."""
    from positioner_bringup.param_check import (
        ParameterCheckError,
        check_files,
        check_node_parameters,
    )

    try:
        checked = {key: check_node_parameters(key, values) for key, values in overrides.items()}
        check_files(checked)
    except ParameterCheckError as error:
        raise GraphError(f'--param {error}') from error
    return checked
