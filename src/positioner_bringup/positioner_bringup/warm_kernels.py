"""Compile every numba kernel of the stack once, so that later processes load it from the cache.

``python -m positioner_bringup.warm_kernels`` (run by ``ros2_ws/bootstrap.sh`` after the build):
the simulator, the pose estimator and the controllers each compile their kernels on first use
(seconds each on a cold cache); the tests and the graph start many short-lived processes, which
then only load the cached machine code (~0.3 s). Prints one line per package with its time.
Without numba (or with ``NUMBA_DISABLE_JIT=1``) the kernels run interpreted and this is a no-op.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


def _warmers() -> list[tuple[str, Callable[[], object]]]:
    from positioner_control.control.warm import warm_up as warm_controller
    from positioner_control.estimation import warm_up as warm_estimator
    from positioner_sim.simulator import warm_up as warm_sim

    return [
        ('positioner_sim', warm_sim),
        ('positioner_control.estimation', warm_estimator),
        ('positioner_control.control', warm_controller),
    ]


def main() -> int:
    """Warm every package's kernels; exit code 1 (with the error) if one fails."""
    from positioner_description.jit import HAVE_NUMBA

    if not HAVE_NUMBA:
        print('warm_kernels: numba is not installed: kernels run interpreted, nothing to compile')
        return 0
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
