"""Errors of the campaigns: every one derives from :class:`CampaignError`."""

from __future__ import annotations


class CampaignError(Exception):
    """Base class of every error raised by ``positioner_campaign``."""


class SpecError(CampaignError, ValueError):
    """A campaign or tuning spec is invalid (the message names the key and what is allowed)."""


class ResumeError(CampaignError):
    """A campaign folder holds results of another spec, or results that cannot be read."""


class ClusterError(CampaignError):
    """The Dask cluster could not be reached or started."""
