"""numba for the compiled kernels of ``rthm_mj.aero`` (the BEM warm step ``bem.jit``, the wind gathers
``wind.gather``), in one place: whether it runs, and how a kernel is compiled.

numba is a dependency (wheels for CPython 3.11-3.13 on the package index, no compiler needed). The numpy paths
stay the reference the tests compare with; they run where numba does not import or ``RTHM_MJ_NUMBA=0`` is set.

Compiled code is cached on disk (``cache=True``): numba writes it beside the source, in the installed package's
``__pycache__``, or, where that is not writable (a system-wide install), in the user's cache directory
(``~/.cache/numba``; ``NUMBA_CACHE_DIR`` overrides both). The first run after an install compiles (~12 s of CPU for
``rthm run``, README Performance); later runs load the cache. Where no cache directory is writable at all, the
kernels are compiled in memory at every start instead of failing.

numba invalidates a cached kernel when its own source file changes, not when a kernel it calls in another file
does, nor when a constant it reads from another file does (numba freezes globals at compile time, and a caller
compiled later links its callees' cached code): such a kernel carries those files' digest (``sources_digest``) in
a closure cell, which numba hashes into its cache key (``rthm_mj.aero.step_jit``, ``bem.jit``, ``bem.bracket_jit``,
``bem.fallback_jit``; tests/test_aero_step_jit.py).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

try:  # the numpy paths are complete without it
    if os.environ.get("RTHM_MJ_NUMBA", "1") == "0":
        raise ImportError("disabled by RTHM_MJ_NUMBA=0")
    import numba
except ImportError:  # pragma: no cover - exercised with RTHM_MJ_NUMBA=0
    numba = None


def available() -> bool:
    """True when the compiled kernels run (numba imports and is not switched off)."""
    return numba is not None


def njit(fn=None, *, fastmath: bool = False, **options):
    """``fn`` compiled (nopython, no GIL, cached on disk where a cache directory is writable); ``fn`` itself
    without numba. ``fastmath``: let the compiler reassociate sums (vectorised reductions; results then differ
    from the numpy path by round-off, which the kernel's test bounds). ``options``: other numba options (e.g.
    ``error_model="numpy"``: x / 0 is inf, as numpy, not an exception). ``@njit`` or ``@njit(fastmath=True)``."""
    if fn is None:
        return lambda f: njit(f, fastmath=fastmath, **options)
    if numba is None:
        return fn
    try:
        return numba.njit(cache=True, nogil=True, fastmath=fastmath, **options)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available": no writable cache directory
        return numba.njit(cache=False, nogil=True, fastmath=fastmath, **options)(fn)


def sources_digest(*modules) -> str:
    """sha256 of the source files of ``modules``: for the cache key of a kernel that calls kernels in them."""
    h = hashlib.sha256()
    for m in modules:
        h.update(Path(m.__file__).read_bytes())
    return h.hexdigest()
