"""Guarded numba import: ``njit`` compiles when numba is installed, else returns the function.

Shared by every package with compiled kernels (the plant, the estimator, the controller). The
kernels are written in the subset of Python that numba compiles (scalar loops, numpy arrays, no
objects), so the very same code runs interpreted when numba is missing or when
``NUMBA_DISABLE_JIT=1`` is set -- much slower, but the same model.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar

F = TypeVar('F', bound=Callable[..., Any])

try:  # pragma: no cover - which branch runs depends on the environment
    import numba as _numba

    HAVE_NUMBA = True

    def njit(function: F) -> F:
        """Compile ``function`` in nopython mode with an on-disk cache."""
        compiled: F = _numba.njit(cache=True)(function)  # type: ignore[assignment]
        return compiled

except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(function: F) -> F:
        """numba is missing: keep the plain Python function (same results, much slower)."""
        return function


def run_interpreted(
    script: str,
    packages: Sequence[ModuleType],
    args: Sequence[str] = (),
    stdin: str | None = None,
    timeout_s: float = 600.0,
) -> str:
    """Run ``python -c script`` with ``NUMBA_DISABLE_JIT=1``; return its standard output.

    The kernels then run as the plain Python they are written in: tests compare that with the
    compiled results. ``packages`` are put first on the child's ``PYTHONPATH`` (their parent
    directories), so it imports the same sources as the caller.
    """
    paths = [str(Path(str(m.__file__)).resolve().parents[1]) for m in packages]
    env = dict(
        os.environ,
        NUMBA_DISABLE_JIT='1',
        PYTHONPATH=os.pathsep.join([*paths, os.environ.get('PYTHONPATH', '')]),
    )
    done = subprocess.run(
        [sys.executable, '-c', script, *args],
        input=stdin,
        env=env,
        check=True,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    return done.stdout
