"""Compile every numba kernel of the stack once, so that later processes load it from the cache.

``python -m positioner_bringup.warm_kernels`` (run by ``ros2_ws/bootstrap.sh`` after the build):
the simulator, the pose estimator and the controllers each compile their kernels on first use
(seconds each on a cold cache); the tests and the graph start many short-lived processes, which
then only load the cached machine code (~0.3 s). Prints one line per package with its time.
Without numba (or with ``NUMBA_DISABLE_JIT=1``) the kernels run interpreted and this is a no-op.

numba's on-disk cache is invalidated only by edits to the file that defines a cached function,
not by edits to the kernels or constants it calls from other files. So the cached machine code
is dropped whenever any source file of a package with kernels changed (a digest over all of
them, kept next to the cache): a warm cache is always the current code.
"""

from __future__ import annotations

import hashlib
import importlib
import sys
import time
from collections.abc import Callable
from pathlib import Path

KERNEL_PACKAGES = ('positioner_description', 'positioner_sim', 'positioner_control')
"""Packages whose modules define or inline numba kernels."""

STAMP_NAME = 'numba-sources.sha256'
CACHE_SUFFIXES = ('.nbi', '.nbc')


def _package_dirs() -> list[Path]:
    dirs = []
    for name in KERNEL_PACKAGES:
        module = importlib.import_module(name)
        dirs.append(Path(str(module.__file__)).resolve().parent)
    return dirs


def sources_digest(package_dirs: list[Path]) -> str:
    """SHA-256 over the path and content of every ``.py`` file of the packages."""
    digest = hashlib.sha256()
    for root in package_dirs:
        for path in sorted(root.rglob('*.py')):
            digest.update(str(path.relative_to(root.parent)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale_cache(package_dirs: list[Path]) -> int:
    """Delete the packages' numba cache files unless the sources are unchanged; files deleted."""
    stamp = package_dirs[0] / '__pycache__' / STAMP_NAME
    current = sources_digest(package_dirs)
    if stamp.exists() and stamp.read_text(encoding='utf8').strip() == current:
        return 0
    removed = 0
    for root in package_dirs:
        for path in root.rglob('__pycache__/*'):
            if path.suffix in CACHE_SUFFIXES:
                path.unlink(missing_ok=True)
                removed += 1
    stamp.parent.mkdir(exist_ok=True)
    stamp.write_text(current + '\n', encoding='utf8')
    return removed


def _warmers() -> list[tuple[str, Callable[[], object]]]:
    from positioner_control.control.warm import warm_up as warm_controller
    from positioner_control.estimation import warm_up as warm_estimator
    from positioner_sim.simulator import warm_up as warm_sim

    return [
        ('positioner_sim', warm_sim),
        ('positioner_control.estimation', warm_estimator),
        ('positioner_control.estimation (model filter)', _warm_model_filter),
        ('positioner_control.estimation (coil force monitor)', _warm_coil_force),
        ('positioner_control.control', warm_controller),
    ]


def _warm_model_filter() -> None:
    from positioner_control.estimation import EstimatorConfig, ModelPoseEstimator
    from positioner_control.estimation.model_estimator import warm_up_model
    from positioner_description import load_stage

    warm_up_model(ModelPoseEstimator(load_stage(), EstimatorConfig(filter='model')))


def _warm_coil_force() -> None:
    from positioner_control.estimation.coil_force_monitor import CoilForceMonitor
    from positioner_description import load_stage

    CoilForceMonitor(load_stage()).warm_up()


def main() -> int:
    """Warm every package's kernels; exit code 1 (with the error) if one fails."""
    from positioner_runtime.jit import HAVE_NUMBA

    if not HAVE_NUMBA:
        print('warm_kernels: numba is not installed: kernels run interpreted, nothing to compile')
        return 0
    removed = drop_stale_cache(_package_dirs())
    if removed:
        print(f'warm_kernels: sources changed: dropped {removed} cached kernel files', flush=True)
    for name, warm in _warmers():
        start = time.perf_counter()
        try:
            warm()
        except Exception as exc:  # noqa: BLE001 - report which package failed, then fail
            print(f'warm_kernels: {name}: {type(exc).__name__}: {exc}', file=sys.stderr)
            return 1
        print(f'warm_kernels: {name} ready in {time.perf_counter() - start:.1f} s', flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
