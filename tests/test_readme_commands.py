"""Every ``positioner ...`` command of README.md and of ``--help`` works as written.

Commands are taken from README.md's code blocks. A synopsis line (with ``[options]``, ``a|b``
choices or UPPERCASE placeholders) must name only options the subcommand has, with the
choices it has; a concrete ``run`` / ``demo`` command is run for real with ``--check`` (every
check of a run, nothing started); any other concrete command must parse.
"""

from __future__ import annotations

import argparse
import re
import shlex

import pytest

from positioner_bringup.cli import build_parser
from positioner_bringup.run_cli import RUN_EXAMPLES
from tests.graph_helpers import REPO, positioner

pytestmark = pytest.mark.ros

CHECKED = ('run', 'demo')
"""Subcommands that take ``--check``."""


def readme_commands() -> list[str]:
    """Every ``positioner ...`` line of README.md's code blocks (continuations joined, comments
    dropped)."""
    commands: list[str] = []
    inside = False
    pending = ''
    for raw in (REPO / 'README.md').read_text('utf8').splitlines():
        if raw.startswith('```'):
            inside = not inside
            continue
        if not inside:
            continue
        line = re.sub(r'\s+#\s.*$', '', raw).rstrip()
        if pending:
            line = f'{pending} {line.strip()}'
            pending = ''
        if line.endswith('\\'):
            pending = line[:-1].rstrip()
            continue
        if line.startswith('positioner '):
            commands.append(line)
        elif pending == '' and line.startswith(' ') and commands and _is_synopsis(commands[-1]):
            commands[-1] += ' ' + line.strip()  # a synopsis wrapped over lines
    return commands


def _is_synopsis(line: str) -> bool:
    return bool(re.search(r'\[--|\||\b[A-Z][A-Z_]{2,}\b', line))


def _subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[name]  # type: ignore[no-any-return]
    raise AssertionError('the CLI has no subcommands')


SYNOPSES = [c for c in readme_commands() if _is_synopsis(c)]
CONCRETE = [c for c in readme_commands() if not _is_synopsis(c)]


def test_the_readme_has_commands_of_both_kinds() -> None:
    assert len(SYNOPSES) >= 5, SYNOPSES
    assert any(shlex.split(c)[1] == 'run' for c in CONCRETE), CONCRETE


@pytest.mark.parametrize('line', SYNOPSES)
def test_a_readme_synopsis_names_only_options_and_choices_the_command_has(line: str) -> None:
    words = shlex.split(line.replace('[', ' ').replace(']', ' '))
    command = words[1]
    parser = _subparser(command)
    options = {s: a for a in parser._actions for s in a.option_strings}
    for i, word in enumerate(words):
        if not word.startswith('--'):
            continue
        assert word in options, f'{line}: positioner {command} has no option {word}'
        choices = options[word].choices
        following = words[i + 1] if i + 1 < len(words) else ''
        if choices is not None and '|' in following:
            assert set(following.split('|')) == set(choices), (
                f'{line}: {word} choices {following} differ from {sorted(choices)}'
            )


@pytest.mark.parametrize('line', [*CONCRETE, *RUN_EXAMPLES])
def test_a_readme_or_help_example_passes_every_check(line: str) -> None:
    words = shlex.split(line)[1:]
    if words[0] not in CHECKED:
        build_parser().parse_args(words)  # exits (a test error) if it does not parse
        return
    if '--check' not in words:
        words.append('--check')
    result = positioner(*words, timeout_s=120)
    assert result.returncode == 0, f'{line}\n{result.stderr}'
    assert 'parameters' in result.stdout


def test_the_run_help_shows_the_examples_that_are_tested() -> None:
    result = positioner('run', '--help', timeout_s=60)
    assert result.returncode == 0, result.stderr
    for example in RUN_EXAMPLES:
        assert example in result.stdout
