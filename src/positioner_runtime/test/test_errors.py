"""Errors of the runtime plumbing: one base class; bad parameter values are ValueErrors."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from positioner_runtime.affinity import cpus_from_value, parse_cpu_list
from positioner_runtime.errors import ConfigError
from positioner_runtime.parameter_spec import ParameterSpec
from positioner_runtime.scheduling import apply_dds_priority, apply_realtime_priority


def _bad_cpu_list() -> None:
    parse_cpu_list('1-x')


def _bad_cpu_value() -> None:
    cpus_from_value(1.5)


def _bad_priority() -> None:
    apply_realtime_priority(100)


def _bad_dds_priority() -> None:
    apply_dds_priority(-1, print, print)


def _bad_parameter_row() -> None:
    ParameterSpec('rate_hz', 1.0, 'rate [Hz]', 2.0, 1.0)


@pytest.mark.parametrize(
    ('call', 'key'),
    [
        (_bad_cpu_list, 'cpu_affinity'),
        (_bad_cpu_value, 'cpu_affinity'),
        (_bad_priority, 'realtime_priority'),
        (_bad_dds_priority, 'dds_priority'),
        (_bad_parameter_row, 'rate_hz'),
    ],
    ids=['cpu_list', 'cpu_value', 'priority', 'dds_priority', 'parameter_row'],
)
def test_a_bad_runtime_value_is_a_runtime_config_error_naming_the_parameter(
    call: Callable[[], None], key: str
) -> None:
    with pytest.raises(ConfigError, match=key):
        call()
