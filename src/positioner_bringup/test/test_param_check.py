"""Every ``--param`` is checked against the node's parameter table before anything starts."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

from positioner_bringup.graph import GraphError, parse_overrides, plan_graph
from positioner_description.stage_loader import default_stage_path
from positioner_driver.calibration import default_calibration_path


def _plan(tmp_path: Path, *params: str, **kwargs: object) -> dict[str, dict[str, object]]:
    plan = plan_graph(
        trajectory={'profile': 'hold'},
        duration_s=1.0,
        bag_dir=tmp_path / 'bag',
        log_dir=tmp_path / 'logs',
        overrides=parse_overrides(list(params)),
        **kwargs,  # type: ignore[arg-type]
    )
    return plan.parameters  # type: ignore[return-value]


@pytest.mark.parametrize(
    ('param', 'node', 'name', 'expected'),
    [
        ('controller.k_gain=[20,20,20,20,20,20]', 'controller', 'k_gain', [20.0] * 6),
        ('sim.mass_scale=1', 'sim', 'mass_scale', 1.0),
        ('sim.noise_rms_m=1e-6', 'sim', 'noise_rms_m', 1e-6),
        ('sim.initial_pose=[0,0,1e-3,0,0,0]', 'sim', 'initial_pose', [0, 0, 1e-3, 0, 0, 0]),
        ('sim.seed=3.0', 'sim', 'seed', 3),
        ('recorder.description=3', 'recorder', 'description', '3'),
        ('trajectory.param.axis=y', 'trajectory', 'param.axis', 'y'),
    ],
)
def test_values_are_converted_to_the_type_the_node_declares(
    tmp_path: Path, param: str, node: str, name: str, expected: object
) -> None:
    value = _plan(tmp_path, param)[node][name]
    assert value == expected
    assert type(value) is type(expected)
    if isinstance(value, list):
        assert all(isinstance(v, float) for v in value)


@pytest.mark.parametrize(
    ('param', 'needles'),
    [
        ('controller.nonexistent_param=3', ['controller.nonexistent_param', 'closest']),
        ('controller.k_gian=[1,1,1,1,1,1]', ["closest is 'k_gain'"]),
        ('controller.k_gain=abc', ['controller.k_gain', 'list of numbers', "'abc'"]),
        ('controller.k_gain=[1,x,1,1,1,1]', ['controller.k_gain', "'x'"]),
        ('sim.mass_scale=heavy', ['sim.mass_scale', 'expected a number']),
        ('sim.mass_scale=100', ['sim.mass_scale', 'outside [0.05, 20]']),
        ('sim.seed=1.5', ['sim.seed', 'expected an integer']),
        ('sim.spin_wait=1', ['sim.spin_wait', 'true or false']),
        ('sim.clock_mode=fast', ['sim.clock_mode', "'fast' is not one of"]),
        ('controller.k_gain=[0,1,1,1,1,1]', ['controller.k_gain', 'outside']),
        ('recorder.flush_period_s=.nan', ['recorder.flush_period_s', 'finite']),
    ],
)
def test_a_bad_parameter_is_refused_with_one_line_naming_it(
    tmp_path: Path, param: str, needles: list[str]
) -> None:
    with pytest.raises(GraphError) as caught:
        _plan(tmp_path, param)
    message = str(caught.value)
    assert '\n' not in message
    assert message.startswith('--param ')
    for needle in needles:
        assert needle in message


def _broken_stage(tmp_path: Path) -> Path:
    raw = yaml.safe_load(default_stage_path().read_text('utf8'))
    raw['platen']['mass_kg'] = 'heavy'
    path = tmp_path / 'heavy.yaml'
    path.write_text(yaml.safe_dump(raw), 'utf8')
    return path


def _broken_calibration(tmp_path: Path) -> Path:
    raw = yaml.safe_load(default_calibration_path().read_text('utf8'))
    raw['sensors']['channels'][1]['gain_m_per_v'] = 'abc'
    path = tmp_path / 'calibration.yaml'
    path.write_text(yaml.safe_dump(raw), 'utf8')
    return path


@pytest.mark.parametrize('node', ['sim', 'controller', 'pose_estimator', 'trajectory'])
def test_a_stage_file_that_does_not_load_is_refused_with_its_key(
    tmp_path: Path, node: str
) -> None:
    path = _broken_stage(tmp_path)
    with pytest.raises(GraphError, match=rf"{node}.stage_path: .*platen.mass_kg: .*'heavy'"):
        _plan(tmp_path, f'{node}.stage_path={path}')


@pytest.mark.parametrize(
    ('make', 'needle'),
    [
        (_broken_calibration, "sensors.channels[1].gain_m_per_v: expected a number, got 'abc'"),
        (lambda tmp: tmp / 'missing.yaml', 'cannot read'),
    ],
)
def test_a_bad_calibration_file_of_the_driver_stage_is_refused_before_the_run(
    tmp_path: Path, make: object, needle: str
) -> None:
    path = make(tmp_path)  # type: ignore[operator]
    with pytest.raises(GraphError) as caught:
        _plan(
            tmp_path,
            f'driver.calibration_file={path}',
            stage='driver',
            clock='realtime',
        )
    assert 'driver.calibration_file' in str(caught.value)
    assert needle in str(caught.value)


def test_cpus_the_process_may_not_use_are_refused(tmp_path: Path) -> None:
    unusable = max(os.sched_getaffinity(0)) + 1
    with pytest.raises(GraphError, match=f'--cpus {unusable}: CPU {unusable} is not available'):
        _plan(tmp_path, cpus=str(unusable))
