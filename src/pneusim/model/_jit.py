"""The decorator that lets one copy of each equation serve both engines.

``jitable`` leaves a function a plain Python function when it is called from Python (the
readable reference path, integrated by scipy) and lets numba compile it when it is called
from compiled code (the fast engine, :mod:`pneusim.engines.compiled`). Without numba it does
nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable)

try:  # pragma: no cover - the branch taken depends on the installation
    from numba.extending import register_jitable as _register

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def _register(f):  # type: ignore[no-redef]
        return f


def jitable(f: F) -> F:
    """Mark ``f`` as callable from compiled code; from Python it stays ``f`` itself.

    Compiled without numba's reference counting (``_nrt=False``): a model function only
    reads and writes the arrays it is given, never makes, keeps or returns one, so the
    counts its caller holds suffice. Counted, every call would add and take one reference
    per array argument, each an atomic operation, which on this model's many small calls
    took a large share of the engine's time; a function that tried to allocate an array
    would fail to compile, not leak. Compiled code alone calls the compiled version, so it
    gets no wrappers for Python callers (:func:`pneusim.engines.cache.compiled`).
    """
    if not HAVE_NUMBA:
        return f
    return _register(_nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)(f)
