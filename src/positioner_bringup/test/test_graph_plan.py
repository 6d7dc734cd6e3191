"""The run plan pins the loop (stage, pose_estimator, controller) when asked, and nothing else."""

from __future__ import annotations

from pathlib import Path

import pytest

from positioner_bringup.graph import GraphError, plan_graph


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
