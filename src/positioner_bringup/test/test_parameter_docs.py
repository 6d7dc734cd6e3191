"""docs/parameters.md is what the tables render; every params file sets declared rows only."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from positioner_bringup.graph import NODES, config_dir
from positioner_bringup.parameter_docs import (
    DOCS_PATH,
    NODE_TABLES,
    STANDARD_PARAMETERS,
    main,
    render,
    repository_root,
)

TABLES = {table.node: table for table in NODE_TABLES}


def test_docs_parameters_md_is_what_the_generator_writes() -> None:
    path = repository_root() / DOCS_PATH
    assert path.read_text('utf8') == render(), (
        'docs/parameters.md is out of date: python -m positioner_bringup.parameter_docs --write'
    )


def test_check_fails_on_a_stale_page_and_write_fixes_it(tmp_path: Path) -> None:
    page = tmp_path / 'parameters.md'
    page.write_text('# stale\n', 'utf8')
    assert main(['--check', '--output', str(page)]) == 1
    assert main(['--write', '--output', str(page)]) == 0
    assert main(['--check', '--output', str(page)]) == 0


def test_every_node_of_the_runner_has_one_section_naming_its_files() -> None:
    assert set(TABLES) == set(NODES)
    page = render()
    for table in NODE_TABLES:
        assert f'## {table.node}\n' in page
        assert (repository_root() / table.table).is_file(), table.table
        assert (repository_root() / table.params_file).is_file(), table.params_file
        assert len({spec.name for spec in table.specs}) == len(table.specs), table.node


@pytest.mark.parametrize('node', sorted(NODES))
def test_the_params_file_sets_only_parameters_the_table_declares(node: str) -> None:
    document = yaml.safe_load((config_dir() / NODES[node].params_file).read_text('utf8'))
    values = document[node]['ros__parameters']
    declared = {spec.name for spec in TABLES[node].specs} | STANDARD_PARAMETERS
    assert set(values) <= declared, sorted(set(values) - declared)


def test_the_stage_description_is_stage_path_on_every_node_that_loads_one() -> None:
    for table in NODE_TABLES:
        names = {spec.name for spec in table.specs}
        assert 'stage_file' not in names, table.node
    loading = {t.node for t in NODE_TABLES if 'stage_path' in {s.name for s in t.specs}}
    assert loading == {'sim', 'driver', 'pose_estimator', 'controller', 'trajectory'}
