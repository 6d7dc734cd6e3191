"""Markdown tables rendered from parameter rows: one line per row, every column filled."""

from __future__ import annotations

from positioner_runtime.parameter_docs import (
    COLUMNS,
    NodeTable,
    range_text,
    render_document,
    render_table,
    type_name,
    unit_text,
)
from positioner_runtime.parameter_spec import ParameterSpec

ROWS = (
    ParameterSpec('rate_hz', 1000.0, 'sample rate [Hz]', 1.0, 2e4),
    ParameterSpec('gains', (1.0, 2.0), 'gains [1/s | rad/s]', 0.0, 10.0, read_only=False),
    ParameterSpec('mode', 'a', 'the mode', choices=('a', 'b')),
    ParameterSpec('topics', ('',), 'topics to record', required=True),
    ParameterSpec('delay_s', 0.0, 'delay [s]', constraints='>= 0'),
    ParameterSpec('on', True, 'switch [bool]'),
)


def test_a_table_has_a_header_and_one_line_per_row() -> None:
    lines = render_table(ROWS).splitlines()
    assert lines[0] == '| ' + ' | '.join(COLUMNS) + ' |'
    assert len(lines) == 2 + len(ROWS)
    assert lines[2] == (
        '| `rate_hz` | double | `1000.0` | Hz | [1.0, 20000.0] | yes | sample rate [Hz] |'
    )
    assert lines[3] == (
        '| `gains` | double[] | `[1.0, 2.0]` | 1/s \\| rad/s | each in [0.0, 10.0] | no (live) '
        '| gains [1/s \\| rad/s] |'
    )


def test_types_defaults_ranges_and_units_of_each_kind_of_row() -> None:
    mode, topics, delay, switch = ROWS[2:]
    assert range_text(mode) == 'one of `a`, `b`'
    assert type_name(topics) == 'string[]'
    assert '(required)' in render_table([topics])
    assert range_text(delay) == '>= 0'
    assert type_name(switch) == 'bool' and unit_text(switch) == 'bool'
    assert type_name(ParameterSpec('n', 3, 'n [1]', 0, 9)) == 'integer'
    assert 'or another type' in type_name(ParameterSpec('c', '', 'c', dynamic_typing=True))


def test_a_document_has_one_section_per_node_naming_its_files() -> None:
    table = NodeTable('sim', 'The sim.', 'src/sim/parameters.py', 'PARAMETERS', 'sim.yaml', ROWS)
    page = render_document([table, table], 'Generated.')
    assert page.startswith('# Node parameters\n\nGenerated.\n\n## sim\n')
    assert page.count('## sim\n') == 2
    assert '`sim.yaml`' in page and '`src/sim/parameters.py` (`PARAMETERS`)' in page
