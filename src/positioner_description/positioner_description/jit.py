"""Guarded numba import: ``njit`` compiles when numba is installed, else returns the function.

Shared by every package with compiled kernels (the plant, the estimator, the controller). The
kernels are written in the subset of Python that numba compiles (scalar loops, numpy arrays, no
objects), so the very same code runs interpreted when numba is missing or when
``NUMBA_DISABLE_JIT=1`` is set -- much slower, but the same model.
"""

from __future__ import annotations

from collections.abc import Callable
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
