"""Errors raised by the stage description: every one derives from :class:`DescriptionError`.

A configuration error names where it comes from in one line, ``<file>: <key>: <reason>``
(:func:`config_message` builds it), e.g.
``stage.yaml: platen.mass_kg: expected a number, got 'heavy'``.
"""

from __future__ import annotations

from pathlib import Path

import yaml


def config_message(file: str | Path, key: str, reason: object) -> str:
    """One line ``<file>: <key>: <reason>``; an empty file or key is left out.

    Parameters
    ----------
    file
        The configuration's source (a path, or e.g. a node name for parameters).
    key
        The dotted key concerned (``platen.mass_kg``); empty when the whole file is concerned.
    reason
        What is wrong; line breaks (e.g. of a YAML parser's message) are folded into spaces.
    """
    text = ' '.join(str(reason).split())
    return ': '.join(part for part in (str(file), key, text) if part)


def yaml_reason(error: yaml.YAMLError) -> str:
    """Why a YAML text does not parse, in one line: ``not valid YAML: line L, column C: ...``."""
    mark = getattr(error, 'problem_mark', None)
    problem = getattr(error, 'problem', None)
    if mark is None or not problem:
        return f'not valid YAML: {error}'
    return f'not valid YAML: line {mark.line + 1}, column {mark.column + 1}: {problem}'


class DescriptionError(Exception):
    """Base class of every error raised by positioner_description."""


class ConfigError(DescriptionError, ValueError):
    """The stage description (or a topic spec) is missing, malformed or inconsistent."""


class UnknownTopicError(DescriptionError, KeyError):
    """A topic name that is not in the topic table."""

    def __str__(self) -> str:
        """The message as given (``KeyError`` would quote it)."""
        return str(self.args[0]) if self.args else ''
