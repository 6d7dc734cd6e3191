"""Errors of the stage description: one base class, config errors are ValueErrors, and a bad
stage file is named in one line with its key and the reason."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

import positioner_description.errors as errors
from positioner_description import ConfigError, DescriptionError, default_stage_path, load_stage
from positioner_description.topics import TopicSpec, topic_by_name


def test_a_malformed_topic_spec_is_a_description_config_error() -> None:
    with pytest.raises(ConfigError, match='depth'):
        TopicSpec('/t', 'a/msg/B', 0)


def test_an_unknown_topic_is_a_description_error_and_a_key_error() -> None:
    with pytest.raises(DescriptionError, match='unknown topic') as caught:
        topic_by_name('/nope')
    assert isinstance(caught.value, KeyError)


def _stage_file(tmp_path: Path, edit: Callable[[dict[str, Any]], None]) -> Path:
    raw = yaml.safe_load(default_stage_path().read_text(encoding='utf-8'))
    edit(raw)
    path = tmp_path / 'stage.yaml'
    path.write_text(yaml.safe_dump(raw), encoding='utf-8')
    return path


def _heavy(raw: dict[str, Any]) -> None:
    raw['platen']['mass_kg'] = 'heavy'


def _no_coils(raw: dict[str, Any]) -> None:
    del raw['coils']


def _noise_in_words(raw: dict[str, Any]) -> None:
    raw['sensors']['noise_rms_m'] = 'small'


def _short_cylinders(raw: dict[str, Any]) -> None:
    raw['buoyancy']['cylinder_length_m'] = 0.001


@pytest.mark.parametrize(
    ('edit', 'key', 'reason'),
    [
        (_heavy, 'platen.mass_kg', "expected a number, got 'heavy'"),
        (_no_coils, 'coils', 'key is missing'),
        (_noise_in_words, 'sensors.noise_rms_m', "expected a number, got 'small'"),
        (_short_cylinders, 'buoyancy.cylinder_length_m', 'too short'),
    ],
    ids=['mass_in_words', 'missing_section', 'noise_in_words', 'inconsistent_value'],
)
def test_a_bad_stage_value_names_the_file_the_key_and_the_reason_in_one_line(
    tmp_path: Path, edit: Callable[[dict[str, Any]], None], key: str, reason: str
) -> None:
    path = _stage_file(tmp_path, edit)
    with pytest.raises(ConfigError) as caught:
        load_stage(path)
    message = str(caught.value)
    assert message.startswith(f'{path}: {key}: '), message
    assert reason in message
    assert '\n' not in message


def test_a_missing_stage_file_names_the_file_and_the_reason(tmp_path: Path) -> None:
    path = tmp_path / 'absent.yaml'
    with pytest.raises(ConfigError) as caught:
        load_stage(path)
    assert (
        str(caught.value)
        == f'{path}: cannot read the stage description: No such file or directory'
    )
    assert isinstance(caught.value.__cause__, OSError)


def test_a_malformed_stage_file_names_the_file_the_line_and_the_reason_in_one_line(
    tmp_path: Path,
) -> None:
    path = tmp_path / 'stage.yaml'
    path.write_text('platen:\n  mass_kg: [1.0,\n', encoding='utf-8')
    with pytest.raises(ConfigError) as caught:
        load_stage(path)
    message = str(caught.value)
    assert message.startswith(f'{path}: not valid YAML: line 3, column 1: '), message
    assert '\n' not in message
    assert isinstance(caught.value.__cause__, yaml.YAMLError)


def test_a_stage_file_that_is_not_a_mapping_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / 'stage.yaml'
    path.write_text('- 1\n- 2\n', encoding='utf-8')
    with pytest.raises(ConfigError, match='must be a mapping, got list') as caught:
        load_stage(path)
    assert str(caught.value).startswith(f'{path}: ')


@pytest.mark.parametrize(
    ('file', 'key', 'reason', 'line'),
    [
        (
            'stage.yaml',
            'platen.mass_kg',
            'must be positive',
            'stage.yaml: platen.mass_kg: must be positive',
        ),
        ('stage.yaml', '', 'not valid YAML:\n  line 2', 'stage.yaml: not valid YAML: line 2'),
    ],
)
def test_config_message_joins_file_key_and_reason_on_one_line(
    file: str, key: str, reason: str, line: str
) -> None:
    assert errors.config_message(file, key, reason) == line
