"""The run plan pins the loop (stage, pose_estimator, controller) when asked, and nothing else."""

from __future__ import annotations

from pathlib import Path

import pytest

from positioner_bringup.graph import GraphError, plan_graph
from positioner_driver.calibration import default_calibration_path


def _plan(tmp_path: Path, **kwargs: object) -> dict[str, dict[str, object]]:
    plan = plan_graph(
        trajectory={'profile': 'hold'},
        duration_s=1.0,
        bag_dir=tmp_path / 'bag',
        log_dir=tmp_path / 'logs',
        **kwargs,  # type: ignore[arg-type]
    )
    return plan.parameters  # type: ignore[return-value]


@pytest.mark.parametrize(('stage', 'clock'), [('sim', 'lockstep'), ('driver', 'realtime')])
def test_cpus_become_the_cpu_affinity_of_the_stage_estimator_and_controller_only(
    tmp_path: Path, stage: str, clock: str
) -> None:
    params = _plan(tmp_path, cpus='1', stage=stage, clock=clock)
    pinned = {key for key, values in params.items() if 'cpu_affinity' in values}
    assert pinned == {stage, 'pose_estimator', 'controller'}
    assert {params[key]['cpu_affinity'] for key in pinned} == {'1'}


def test_without_cpus_no_node_is_pinned(tmp_path: Path) -> None:
    params = _plan(tmp_path)
    assert not any('cpu_affinity' in values for values in params.values())


def test_a_malformed_cpu_list_is_refused_before_the_run(tmp_path: Path) -> None:
    with pytest.raises(GraphError, match="--cpus: cpu_affinity '0,,1'"):
        _plan(tmp_path, cpus='0,,1')


@pytest.mark.parametrize(
    ('kwargs', 'message'),
    [
        ({'backend': 'nidaqmx'}, 'backend and calibration_file apply to the driver stage only'),
        ({'calibration_file': 'lab.yaml'}, 'apply to the driver stage only'),
        (
            {'stage': 'driver', 'clock': 'realtime', 'backend': 'nidaqmx'},
            "backend 'nidaqmx' needs a calibration_file",
        ),
    ],
)
def test_a_driver_backend_is_refused_where_it_cannot_run(
    tmp_path: Path, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(GraphError, match=message):
        _plan(tmp_path, **kwargs)


@pytest.mark.parametrize(('backend', 'autostart'), [('sim', True), ('nidaqmx', False)])
def test_the_driver_arms_by_itself_on_the_sim_backend_only(
    tmp_path: Path, backend: str, autostart: bool
) -> None:
    calibration = (
        '' if backend == 'sim' else str(default_calibration_path('calibration_lab_example.yaml'))
    )
    params = _plan(
        tmp_path, stage='driver', clock='realtime', backend=backend, calibration_file=calibration
    )
    assert params['driver']['autostart'] is autostart
    assert params['driver']['backend'] == backend
    assert params['driver']['calibration_file'] == calibration


@pytest.mark.parametrize(
    ('kwargs', 'waits'),
    [
        ({}, True),  # lockstep, one process per node: the sim waits for the recorder
        ({'clock': 'realtime'}, True),
        ({'record': False}, False),  # nothing to wait for
        ({'topology': 'composed'}, False),  # the loop host waits itself (wait_for_topics)
    ],
)
def test_the_sim_waits_for_the_recorder_to_subscribe_every_loop_topic_when_it_records(
    tmp_path: Path, kwargs: dict[str, object], waits: bool
) -> None:
    from positioner_description.topics import SAMPLE_INDEXED

    params = _plan(tmp_path, **kwargs)
    wanted = params.get('sim', {}).get('wait_for_recorder')
    if waits:
        assert wanted == [spec.name for spec in SAMPLE_INDEXED]
        # the recorder announces each once its reader matched the topic's one publisher
        assert params['recorder']['expect_publishers'] == [f'{t}=1' for t in wanted]
    else:
        assert not wanted


def test_the_loop_host_waits_for_the_recorder_readers_of_every_loop_topic(
    tmp_path: Path,
) -> None:
    from positioner_bringup.graph import LOOP_TOPICS

    params = _plan(tmp_path, topology='composed')
    assert params['loop']['wait_for_topics'] == list(LOOP_TOPICS['sim'])
    expected = [f'{t}=1' for t in LOOP_TOPICS['sim']]
    assert params['recorder']['expect_publishers'] == expected
