"""Root conftest: make every src/<pkg> importable without a build, load shared fixtures.

Pure core tests thus run from a plain checkout; with `source ros2_ws/activate` the installed
(symlinked, develop-mode) packages resolve to the same source files.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent

for _pkg in sorted((ROOT / 'src').glob('*/package.xml')):
    _path = str(_pkg.parent)
    if _path not in sys.path:
        sys.path.insert(0, _path)
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# ROS domain per run, node fixtures, /dev/shm cleanup: for src/*/test and tests/ alike
pytest_plugins = ['positioner_bringup.pytest_plugin']
