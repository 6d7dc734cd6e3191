"""Runs loaded from bags made here with rosbags' Writer: complete, partial, odd bags."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from positioner_analysis import MetricsResult, MissingDataError, compute_metrics, load_run
from positioner_analysis.evaluate import RAW_MISSING
from positioner_analysis.outputs import write_run_outputs
from positioner_control.estimation import raw_poses
from positioner_description import load_stage, sensor_readings

MSG_DIR = Path(__file__).resolve().parents[2] / 'positioner_msgs' / 'msg'
RATE_HZ = 200.0
DURATION_S = 12.0
OFFSET_M = 5e-6
TRUTH_OFFSET_M = 3e-6
RAW_OFFSET = np.array([0.0, 4e-6, 0.0, 7e-6, 0.0, 0.0])
"""The pose the raw sensor readings of each sample give, less the setpoint [m, rad]."""
STAGE = load_stage()
LATENCY_S = 0.5e-3
T0_NS = 1_700_000_000_000_000_000
ALL = ('state', 'truth', 'setpoint', 'currents', 'sensors', 'status')


def typestore() -> Typestore:
    store = get_typestore(Stores.ROS2_JAZZY)
    for path in sorted(MSG_DIR.glob('*.msg')):
        store.register(
            get_types_from_msg(path.read_text('utf8'), f'positioner_msgs/msg/{path.stem}')
        )
    return store


STORE = typestore()
TYPES = {
    'state': ('/positioner/state', 'positioner_msgs/msg/PlatenState'),
    'truth': ('/positioner/sim/true_state', 'positioner_msgs/msg/PlatenState'),
    'setpoint': ('/positioner/setpoint', 'positioner_msgs/msg/Setpoint'),
    'currents': ('/positioner/coil_currents', 'positioner_msgs/msg/CoilCurrents'),
    'sensors': ('/positioner/sensors', 'positioner_msgs/msg/SensorReadings'),
    'status': ('/positioner/controller/status', 'positioner_msgs/msg/ControllerStatus'),
}


def header(stamp_ns: int) -> Any:
    std = STORE.types
    return std['std_msgs/msg/Header'](
        stamp=std['builtin_interfaces/msg/Time'](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9),
        frame_id='stator',
    )


def sine_y(t: float) -> float:
    return 2e-3 * math.sin(2 * math.pi * 0.25 * (t - 1.0)) if t >= 1.0 else 0.0


def messages(k: int) -> Iterator[tuple[str, Any, int]]:
    """(kind, message, receive stamp [ns]) of sample k of a Y-sine run (sine from t = 1 s)."""
    t = k / RATE_HZ
    ns = T0_NS + round(t * 1e9)
    sp = np.array([0.0, sine_y(t), 2e-3, 0.0, 0.0, 0.0])
    types = STORE.types
    zeros6 = np.zeros(6)
    pose = sp + np.array([0.0, OFFSET_M, 0.0, 0.0, 0.0, 0.0])
    truth = sp + np.array([0.0, TRUTH_OFFSET_M, 0.0, 0.0, 0.0, 0.0])
    yield (
        'sensors',
        types[TYPES['sensors'][1]](
            header=header(ns),
            distance=sensor_readings(STAGE, sp + RAW_OFFSET),
            status=np.zeros(6, dtype=np.uint8),
            sample_index=k + 1,
        ),
        ns,
    )
    for kind, p in (('state', pose), ('truth', truth)):
        yield (
            kind,
            types[TYPES[kind][1]](
                header=header(ns),
                pose=p,
                velocity=zeros6,
                fit_residual=0.0,
                valid=True,
                sample_index=k + 1,
                sensor_status=np.zeros(6, dtype=np.uint8),
            ),
            ns,
        )
    yield (
        'setpoint',
        types[TYPES['setpoint'][1]](
            header=header(ns), pose=sp, velocity=zeros6, acceleration=zeros6
        ),
        ns,
    )
    cmd_ns = ns + round(LATENCY_S * 1e9)
    yield (
        'currents',
        types[TYPES['currents'][1]](
            header=header(cmd_ns),
            current=np.array([0, 0, 0, 0, 0.055, 0.055, 0.055, 0.055]),
            sample_index=k + 1,
        ),
        cmd_ns,
    )
    yield (
        'status',
        types[TYPES['status'][1]](
            header=header(cmd_ns),
            sample_index=k + 1,
            controller='asmc',
            tracking_error=zeros6,
            sliding_surface=zeros6,
            wrench_command=zeros6,
            virtual_control=zeros6,
            saturated=k % 4 == 0,
            coil_saturated=np.zeros(8, dtype=bool),
            saturation_scale=1.0,
            norm_a_hat=k * 1e-3,
            norm_bd_hat=0.0,
            norm_bu_hat=1.0,
            norm_wc_hat=0.5,
            adaptation_frozen=False,
            coil_power=0.0477,
            setpoint_clamped=False,
            coil_excluded=np.zeros(8, dtype=bool),
            coil_reason='',
        ),
        cmd_ns,
    )


def make_bag(
    path: Path, kinds: tuple[str, ...] = ALL, extra: bool = False, shuffle_states: bool = False
) -> Path:
    """Write a Y-sine bag with the given topics; optionally extra topics, shuffled states."""
    rng = np.random.default_rng(11)
    order = np.arange(int(DURATION_S * RATE_HZ))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {kind: writer.add_connection(*TYPES[kind], typestore=STORE) for kind in kinds}
        chatter = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=STORE)
        states: list[tuple[Any, int]] = []
        for k in order:
            for kind, msg, ns in messages(int(k)):
                if kind not in conns:
                    continue
                if shuffle_states and kind == 'state':
                    states.append((msg, ns))
                    continue
                writer.write(conns[kind], ns, STORE.serialize_cdr(msg, TYPES[kind][1]))
            if extra and k % 10 == 0:
                text = STORE.types['std_msgs/msg/String'](data=f'tick {k}')
                writer.write(
                    chatter,
                    T0_NS + int(k) * 5_000_000,
                    STORE.serialize_cdr(text, 'std_msgs/msg/String'),
                )
        for i in rng.permutation(len(states)):
            msg, ns = states[i]
            writer.write(conns['state'], ns, STORE.serialize_cdr(msg, TYPES['state'][1]))
    return path


@pytest.fixture(scope='module')
def complete_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_bag(tmp_path_factory.mktemp('bags') / 'complete')


def test_complete_bag_gives_the_offsets_latency_and_adaptive_norms(complete_bag: Path) -> None:
    run = load_run(complete_bag)
    result = compute_metrics(run, 'y_sine')
    assert run.notes == ()
    assert result.controller == 'asmc'
    assert result.value('y_rms_tracking_error') == pytest.approx(OFFSET_M, rel=1e-6)
    assert result.value('y_rms_tracking_error', 'truth') == pytest.approx(TRUTH_OFFSET_M, rel=1e-6)
    assert result.value('control_latency_mean', 'recorded') == pytest.approx(LATENCY_S, abs=1e-9)
    assert result.value('sensor_period_mean', 'recorded') == pytest.approx(1 / RATE_HZ, rel=1e-6)
    assert result.value('saturation_time_fraction', 'recorded') == pytest.approx(0.25, abs=1e-3)
    assert result.value('norm_a_hat_max', 'recorded') == pytest.approx(
        (DURATION_S * RATE_HZ - 1) * 1e-3
    )
    assert result.value('lost_sensor_samples', 'recorded') == 0


@pytest.mark.parametrize(
    ('kinds', 'mentioned', 'missing_metric'),
    [
        (('state', 'setpoint', 'currents'), '/positioner/sim/true_state', 'norm_*_hat_*'),
        (
            ('state', 'truth', 'currents', 'sensors', 'status'),
            '/positioner/setpoint',
            'y_rms_tracking_error',
        ),
        (('setpoint', 'currents', 'sensors'), '/positioner/state', 'y_rms_tracking_error'),
        (('state', 'setpoint'), '/positioner/coil_currents', 'command_*'),
    ],
)
def test_bag_missing_topics_says_what_could_not_be_computed(
    tmp_path: Path, kinds: tuple[str, ...], mentioned: str, missing_metric: str
) -> None:
    run = load_run(make_bag(tmp_path / 'partial', kinds))
    result = compute_metrics(run, 'y_sine')
    assert any(mentioned in note for note in result.notes), result.notes
    assert any(x.name == missing_metric for x in result.not_computed), result.not_computed
    report = write_run_outputs(tmp_path / 'run', run, 'y_sine', 'asmc')
    assert mentioned in report.read_text('utf8')


def test_bag_with_extra_topics_gives_the_same_metrics(tmp_path: Path, complete_bag: Path) -> None:
    extra = compute_metrics(load_run(make_bag(tmp_path / 'extra', extra=True)), 'y_sine')
    plain = compute_metrics(load_run(complete_bag), 'y_sine')
    assert extra.metrics == plain.metrics


def test_bag_with_out_of_order_stamps_is_sorted_noted_and_gives_the_same_metrics(
    tmp_path: Path, complete_bag: Path
) -> None:
    run = load_run(make_bag(tmp_path / 'shuffled', shuffle_states=True))
    assert any('out-of-order' in note for note in run.notes), run.notes
    assert np.all(np.diff(run.t_s) >= 0)
    shuffled = compute_metrics(run, 'y_sine')
    plain = compute_metrics(load_run(complete_bag), 'y_sine')
    assert shuffled.value('y_rms_tracking_error') == plain.value('y_rms_tracking_error')


def test_a_path_that_is_not_a_bag_raises_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(MissingDataError, match='cannot analyse'):
        load_run(tmp_path / 'nothing_here')


def test_run_outputs_of_a_bag_have_every_file_and_valid_metrics_json(
    tmp_path: Path, complete_bag: Path
) -> None:
    report = write_run_outputs(tmp_path / 'run', load_run(complete_bag), 'y_sine', 'asmc')
    folder = report.parent
    data = json.loads((folder / 'metrics.json').read_text('utf8'))
    assert {'experiment', 'controller', 'metrics'} <= set(data)
    assert (data['experiment'], data['controller']) == ('y_sine', 'asmc')
    for item in data['metrics']:
        assert {'name', 'unit', 'value', 'paper', 'source'} <= set(item)
        assert item['source'] in ('raw', 'estimate', 'truth', 'recorded')
        assert isinstance(item['value'], float | int)
    named = {(x['name'], x['source']) for x in data['metrics']}
    assert {('y_rms_tracking_error', 'estimate'), ('y_rms_tracking_error', 'truth')} <= named
    for name in ('pose', 'tracking_error', 'coil_currents', 'adaptive_norms', 'timing'):
        png = folder / 'plots' / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert f'plots/{name}.png' in report.read_text('utf8')
        assert f'plots/{name}.png' in (folder / 'report.html').read_text('utf8')
    header = (folder / 'timeseries.csv').read_text('utf8').splitlines()[0].split(',')
    assert header[:2] == ['t_s', 'valid'] and 'truth_y' in header and 'i_z4_a' in header


def raw_solver(distance: Any, status: Any) -> Any:
    return raw_poses(STAGE, distance, status)


@pytest.fixture(scope='module')
def raw_result(complete_bag: Path) -> MetricsResult:
    return compute_metrics(load_run(complete_bag, raw_solver=raw_solver), 'y_sine')


@pytest.mark.parametrize(
    ('name', 'source', 'expected'),
    [
        ('y_rms_tracking_error', 'raw', RAW_OFFSET[1]),
        ('psi_rms_tracking_error', 'raw', RAW_OFFSET[3]),
        ('phi_rms_tracking_error', 'raw', 0.0),
        ('y_rms_tracking_error', 'estimate', OFFSET_M),
        ('y_rms_tracking_error', 'truth', TRUTH_OFFSET_M),
        ('y_raw_sensor_error_rms', 'truth', RAW_OFFSET[1] - TRUTH_OFFSET_M),
    ],
)
def test_raw_sensor_samples_solved_one_by_one_are_a_source_beside_estimate_and_truth(
    raw_result: MetricsResult, name: str, source: Any, expected: float
) -> None:
    assert raw_result.value(name, source) == pytest.approx(expected, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize(
    ('kinds', 'solver'),
    [(('state', 'truth', 'setpoint', 'currents', 'status'), raw_solver), (ALL, None)],
)
def test_a_run_without_raw_sensor_samples_reports_so_and_the_other_sources(
    tmp_path: Path, kinds: tuple[str, ...], solver: Any
) -> None:
    run = load_run(make_bag(tmp_path / 'bag', kinds), raw_solver=solver)
    result = compute_metrics(run, 'y_sine')
    assert not [x for x in result.metrics if x.source == 'raw']
    assert any(x.name == '*' and x.source == 'raw' for x in result.not_computed)
    assert result.value('y_rms_tracking_error', 'estimate') == pytest.approx(OFFSET_M, rel=1e-6)
    text = write_run_outputs(tmp_path / 'run', run, 'y_sine', 'asmc').read_text('utf8')
    assert RAW_MISSING in text


@pytest.fixture(scope='module')
def raw_report(tmp_path_factory: pytest.TempPathFactory, complete_bag: Path) -> str:
    run = load_run(complete_bag, raw_solver=raw_solver)
    folder = tmp_path_factory.mktemp('raw_report')
    return write_run_outputs(folder, run, 'y_sine', 'asmc').read_text('utf8')


@pytest.mark.parametrize(
    'row', ['| y | 4 um | 5 um | 3 um |', '| psi | 7 urad | 0 urad | 0 urad |']
)
def test_report_tables_each_axis_rms_error_rotations_included_from_each_source(
    raw_report: str, row: str
) -> None:
    table = raw_report.split('## Tracking error per axis')[1].split('##')[0]
    assert row in table
