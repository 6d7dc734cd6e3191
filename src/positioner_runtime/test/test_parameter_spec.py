"""One parameter row: validated on construction, one descriptor per ROS type."""

from __future__ import annotations

import pytest

from positioner_runtime.parameter_spec import ParameterSpec


@pytest.mark.parametrize(
    ('kwargs', 'message'),
    [
        ({'low': 0.0}, 'both low and high'),
        ({'low': 2.0, 'high': 1.0}, 'low 2.0 > high 1.0'),
        ({'choices': ('a', 'b')}, "default 1.0 not in \\('a', 'b'\\)"),
    ],
)
def test_a_malformed_row_is_rejected_with_the_reason(
    kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        ParameterSpec('x', 1.0, 'x [m]', **kwargs)  # type: ignore[arg-type]


def test_a_tuple_default_is_declared_as_a_list() -> None:
    assert ParameterSpec('v', (1.0, 2.0), 'v [m]').declared_default == [1.0, 2.0]
    assert ParameterSpec('f', 1.5, 'f [m]').declared_default == 1.5


def test_descriptors_carry_the_range_of_each_type() -> None:
    from positioner_runtime import parameter_node as node_module  # rclpy side

    floats = node_module.descriptor_of(ParameterSpec('f', 1.0, 'f [m]', 0.0, 2.0))
    assert floats.read_only
    assert (
        floats.floating_point_range[0].from_value,
        floats.floating_point_range[0].to_value,
    ) == (
        0.0,
        2.0,
    )
    ints = node_module.descriptor_of(ParameterSpec('i', 3, 'i [1]', 1, 9, read_only=False))
    assert not ints.read_only
    assert (ints.integer_range[0].from_value, ints.integer_range[0].to_value) == (1, 9)
    arrays = node_module.descriptor_of(ParameterSpec('a', (1.0,), 'a [1]', 0.0, 5.0))
    assert arrays.additional_constraints == 'every element in [0.0, 5.0]'
    choice = node_module.descriptor_of(ParameterSpec('c', 'b', 'c', choices=('a', 'b')))
    assert choice.additional_constraints == 'one of a, b'
