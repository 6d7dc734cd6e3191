"""Shared fixtures of the driver tests: the stage, the shipped sim calibration, a lockstep rig."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from positioner_description import Stage, load_stage

sys.path.insert(0, str(Path(__file__).resolve().parent))

from positioner_driver.calibration import (  # noqa: E402
    Calibration,
    default_calibration_path,
    load_calibration,
)


@pytest.fixture(scope='session')
def stage() -> Stage:
    return load_stage()


@pytest.fixture(scope='session')
def calibration() -> Calibration:
    return load_calibration(default_calibration_path())
