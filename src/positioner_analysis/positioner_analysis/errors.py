"""Errors of the run analysis: every one derives from :class:`AnalysisError`."""

from __future__ import annotations


class AnalysisError(Exception):
    """Base class of every error raised by ``positioner_analysis``."""


class MissingDataError(AnalysisError):
    """The run lacks the data a metric, window or plot needs (the message says which)."""


class OptionalDependencyError(AnalysisError, ImportError):
    """An optional package (pandas) is needed for the requested export but not installed."""
