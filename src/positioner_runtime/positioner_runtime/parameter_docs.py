"""Markdown parameter tables rendered from :class:`ParameterSpec` rows (pure, no rclpy).

``docs/parameters.md`` is generated from every node's table, never written by hand:
:func:`render_document` renders one section per :class:`NodeTable`
(``python -m positioner_bringup.parameter_docs --write`` lists the seven nodes and writes the
file; a test fails when the file differs from what it renders).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from positioner_runtime.parameter_spec import ParameterSpec, ParamValue

COLUMNS = ('parameter', 'type', 'default', 'unit', 'range / choices', 'read-only', 'description')
"""The columns of every table."""

_UNIT = re.compile(r'\[([^\]]+)\]')


@dataclass(frozen=True)
class NodeTable:
    """One node's section: its name, where its rows are defined and which file sets them.

    Attributes
    ----------
    node
        The node name (= the key of its params file).
    summary
        One sentence on what the node does.
    table
        The module file that defines the rows, relative to the repository root.
    table_name
        The name of the rows in that module.
    params_file
        The params file that sets them, relative to the repository root.
    specs
        The rows, in the order the node declares them.
    """

    node: str
    summary: str
    table: str
    table_name: str
    params_file: str
    specs: tuple[ParameterSpec, ...]


def type_name(spec: ParameterSpec) -> str:
    """The ROS parameter type of a row (``double[]`` for a tuple of numbers)."""
    default = spec.default
    if isinstance(default, bool):
        name = 'bool'
    elif isinstance(default, int):
        name = 'integer'
    elif isinstance(default, float):
        name = 'double'
    elif isinstance(default, str):
        name = 'string'
    elif default and all(isinstance(v, str) for v in default):
        name = 'string[]'
    else:
        name = 'double[]'
    return f'{name} (or another type)' if spec.dynamic_typing else name


def _value_text(value: ParamValue | float) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, tuple):
        return '[' + ', '.join(_value_text(v) for v in value) + ']'
    return repr(value)


def default_text(spec: ParameterSpec) -> str:
    """The default as a params file writes it (``required`` rows have none)."""
    return '(required)' if spec.required else f'`{_value_text(spec.default)}`'


def unit_text(spec: ParameterSpec) -> str:
    """The unit(s) the description gives in brackets (``[Hz]``), or empty."""
    return ', '.join(dict.fromkeys(_UNIT.findall(spec.description)))


def range_text(spec: ParameterSpec) -> str:
    """The allowed range, choices and other constraints of a row, or empty."""
    parts = []
    if spec.low is not None and spec.high is not None:
        bounds = f'[{_value_text(spec.low)}, {_value_text(spec.high)}]'
        parts.append(f'each in {bounds}' if isinstance(spec.default, tuple) else bounds)
    if spec.choices:
        parts.append('one of ' + ', '.join(f'`{c}`' if c else "`''`" for c in spec.choices))
    if spec.constraints:
        parts.append(spec.constraints)
    return '; '.join(parts)


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def render_table(specs: Iterable[ParameterSpec]) -> str:
    """One Markdown table (see :data:`COLUMNS`), one line per row, in the given order."""
    lines = ['| ' + ' | '.join(COLUMNS) + ' |', '|' + '---|' * len(COLUMNS)]
    for spec in specs:
        cells = (
            f'`{spec.name}`',
            type_name(spec),
            default_text(spec),
            unit_text(spec),
            range_text(spec),
            'yes' if spec.read_only else 'no (live)',
            spec.description,
        )
        lines.append('| ' + ' | '.join(_cell(c) for c in cells) + ' |')
    return '\n'.join(lines) + '\n'


def render_section(table: NodeTable) -> str:
    """A node's heading, where its rows come from, and its table."""
    return (
        f'## {table.node}\n\n{table.summary} Set in `{table.params_file}`; every row is '
        f'defined in `{table.table}` (`{table.table_name}`).\n\n{render_table(table.specs)}'
    )


def render_document(tables: Sequence[NodeTable], intro: str) -> str:
    """The whole page: a title, ``intro``, then one section per node."""
    sections = '\n'.join(render_section(t) for t in tables)
    return f'# Node parameters\n\n{intro.strip()}\n\n{sections}'
