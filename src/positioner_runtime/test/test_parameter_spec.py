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


def test_a_text_tuple_is_a_string_array_and_values_are_coerced_without_loss() -> None:
    assert ParameterSpec('t', ('',), 't').declared_default == ['']
    rate = ParameterSpec('rate_hz', 1.0, 'rate [Hz]')
    ticks = ParameterSpec('ticks', 1, 'ticks [1]')
    assert rate.coerced(500) == 500.0 and isinstance(rate.coerced(500), float)
    assert ticks.coerced(2.0) == 2 and isinstance(ticks.coerced(2.0), int)
    assert ticks.coerced(2.5) == 2.5  # not integral: left for the type check to reject
    assert rate.coerced(True) is True
    assert ParameterSpec('on', False, 'on').coerced(1) == 1


@pytest.mark.ros
def test_a_required_row_is_declared_by_type_only_and_overrides_get_their_descriptor() -> None:
    import rclpy
    from rclpy.exceptions import ParameterUninitializedException
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from positioner_runtime.parameter_node import declare_over_overrides, declare_parameters

    rclpy.init()
    try:
        node = Node('parameter_spec_test')
        declare_parameters(node, [ParameterSpec('topics', ('',), 'topics', required=True)])
        with pytest.raises(ParameterUninitializedException):
            node.get_parameter('topics').value  # noqa: B018
        node.destroy_node()
        node = Node(
            'parameter_override_test',
            allow_undeclared_parameters=True,
            automatically_declare_parameters_from_overrides=True,
            parameter_overrides=[Parameter('rate_hz', value=500), Parameter('n', value=50)],
        )
        rejected = declare_over_overrides(
            node,
            [ParameterSpec('rate_hz', 1.0, 'rate [Hz]'), ParameterSpec('n', 1, 'n [1]', 0, 9)],
        )
        assert node.get_parameter('rate_hz').value == 500.0
        assert node.get_parameter('n').value == 1  # out of range: the default, and the reason
        assert len(rejected) == 1 and rejected[0].startswith('parameter n: ')
        assert node.describe_parameter('rate_hz').read_only
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
