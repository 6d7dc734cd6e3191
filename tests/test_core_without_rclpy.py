"""Every pure core module imports with rclpy absent (the pure-core / thin-node rule).

Node modules (``*_node.py``) and the ROS plumbing listed in ``PLUMBING`` may import rclpy;
everything else under ``src/<pkg>/<pkg>/`` must not, directly or through what it imports.
The packages in ``ROS_FREE_PACKAGES`` (the stage description, the bag tools, the run
analysis) hold no node module at all: every one of their modules imports without rclpy, so
they are usable on a machine without ROS, like rosbags.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# ROS plumbing modules that may import rclpy besides the *_node.py files (none: shared node
# plumbing is named *_node.py too, e.g. positioner_runtime/ros_node.py; the runner and CLI only
# start processes, so they stay rclpy-free).
PLUMBING: set[str] = set()

# Packages with no rclpy anywhere (no *_node.py either).
ROS_FREE_PACKAGES = (
    'positioner_description',
    'positioner_bag',
    'positioner_analysis',
    'positioner_campaign',
)

BLOCKER = """
import importlib, importlib.abc, json, sys
class BlockRclpy(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == 'rclpy' or name.startswith('rclpy.'):
            raise ImportError(f'rclpy is blocked in core modules (importing {name})')
        return None
sys.meta_path.insert(0, BlockRclpy())
failures = {}
for module in json.loads(sys.argv[1]):
    try:
        importlib.import_module(module)
    except Exception as error:
        failures[module] = f'{type(error).__name__}: {error}'
print(json.dumps(failures))
"""


def core_modules() -> list[str]:
    """Dotted names of every core module of every package under src/."""
    modules = []
    for package_xml in sorted((ROOT / 'src').glob('*/package.xml')):
        package_root = package_xml.parent
        python_root = package_root / package_root.name
        for path in sorted(python_root.rglob('*.py')):
            if path.name.endswith('_node.py'):
                continue
            relative = path.relative_to(package_root).with_suffix('')
            parts = list(relative.parts)
            if parts[-1] == '__init__':
                parts.pop()
            name = '.'.join(parts)
            if name not in PLUMBING:
                modules.append(name)
    return modules


def test_there_are_core_modules_to_check() -> None:
    modules = core_modules()
    for expected in (
        'positioner_description.stage',
        'positioner_sim.plant',
        'positioner_control.control.controller',
        'positioner_control.estimation.estimator',
        'positioner_driver.safety',
        'positioner_analysis.metrics',
        'positioner_bag.reader',
    ):
        assert expected in modules


def package_modules(package: str) -> list[str]:
    """Dotted names of every module of one package under src/, node modules included."""
    python_root = ROOT / 'src' / package / package
    modules = []
    for path in sorted(python_root.rglob('*.py')):
        parts = list(path.relative_to(python_root.parent).with_suffix('').parts)
        if parts[-1] == '__init__':
            parts.pop()
        modules.append('.'.join(parts))
    return modules


@pytest.mark.parametrize('package', ROS_FREE_PACKAGES)
def test_ros_free_packages_have_modules_and_no_node_module(package: str) -> None:
    modules = package_modules(package)
    assert package in modules and len(modules) > 3
    assert [m for m in modules if m.endswith('_node')] == []


def test_core_modules_import_with_rclpy_blocked() -> None:
    modules = sorted(set(core_modules()).union(*(package_modules(p) for p in ROS_FREE_PACKAGES)))
    paths = [str(p.parent) for p in sorted((ROOT / 'src').glob('*/package.xml'))]
    env_path = ':'.join(paths)
    result = subprocess.run(
        [sys.executable, '-c', BLOCKER, json.dumps(modules)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env={**__import__('os').environ, 'PYTHONPATH': env_path},
    )
    assert result.returncode == 0, result.stderr
    failures = json.loads(result.stdout.strip().splitlines()[-1])
    assert failures == {}, '\n'.join(f'{m}: {e}' for m, e in failures.items())
