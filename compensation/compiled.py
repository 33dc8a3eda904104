"""numba for the compensators' compiled kernels (``rls_jit``: the adaptive compensator; ``timing_adapt`` and
``preview_inverse``: the default's per-exchange step), in one place: whether it runs, and how a kernel is compiled.

The switch and the options are ``rthm_mj.aero.compiled``'s (the same ``RTHM_MJ_NUMBA`` variable: ``0`` runs the
numpy paths alone; cached on disk, no GIL, compiled in memory where no cache directory is writable); the gate is
repeated here because compensation imports nothing of ours outside itself (tests/test_import_graph.py).

A kernel reads the constants of its own file only: numba freezes a global into the compiled code and invalidates
its disk cache when the kernel's own source file changes, not when another file does.
"""

from __future__ import annotations

import os

try:  # the numpy paths are complete without it
    if os.environ.get("RTHM_MJ_NUMBA", "1") == "0":
        raise ImportError("disabled by RTHM_MJ_NUMBA=0")
    import numba
except ImportError:  # pragma: no cover - exercised with RTHM_MJ_NUMBA=0
    numba = None


def available() -> bool:
    """True when the compiled kernels run (numba imports and is not switched off)."""
    return numba is not None


def njit(fn):
    """``fn`` compiled (nopython, no GIL, cached where a cache directory is writable); ``fn`` itself without numba."""
    if numba is None:
        return fn
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available": no writable cache directory
        return numba.njit(cache=False, nogil=True)(fn)
