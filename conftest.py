"""Root conftest: make every src/<pkg> importable without a build, load shared fixtures.

Pure core tests thus run from a plain checkout; with `source ros2_ws/activate` the installed
(symlinked, develop-mode) packages resolve to the same source files.

Test data that is not in the repository: the bags written by the real ``ros2 bag`` live in
``shared/testdata/rosbag2-made`` of the folder ``shared/`` next to the repository (or under
``$POSITIONER_SHARED``). Only the tests that take the :func:`rosbag2_made` fixture need it;
without it they fail with the expected path, and every other test still runs.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent
SHARED = Path(os.environ.get('POSITIONER_SHARED', ROOT.parent / 'shared'))
ROSBAG2_MADE = SHARED / 'testdata' / 'rosbag2-made'

for _pkg in sorted((ROOT / 'src').glob('*/package.xml')):
    _path = str(_pkg.parent)
    if _path not in sys.path:
        sys.path.insert(0, _path)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# ROS domain per run, node fixtures, /dev/shm cleanup: for src/*/test and tests/ alike
pytest_plugins = ['positioner_bringup.pytest_plugin']


MISSING_ROSBAG2_MADE = (
    f'the rosbag2-made test bags are missing: expected the folder {ROSBAG2_MADE} '
    '(shared/testdata/rosbag2-made next to the repository, or set POSITIONER_SHARED to the '
    'folder holding testdata/)'
)


@pytest.fixture(scope='session')
def rosbag2_made() -> Path:
    """The folder of bags recorded by the real rosbag2 (``shared/testdata/rosbag2-made``).

    Looked up when a test runs, never at collection: a checkout without ``shared/`` collects
    and runs every other test, and each test that takes this fixture fails (not skips) with
    :data:`MISSING_ROSBAG2_MADE` (see :func:`pytest_runtest_call`).
    """
    return ROSBAG2_MADE


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_call(item: pytest.Item) -> None:
    """Fail a test that takes ``rosbag2_made`` when the folder is missing (one line)."""
    if 'rosbag2_made' in getattr(item, 'fixturenames', ()) and not ROSBAG2_MADE.is_dir():
        pytest.fail(MISSING_ROSBAG2_MADE, pytrace=False)
