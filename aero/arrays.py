"""What the numerical substructure's parts may assume of an array they are handed."""

from __future__ import annotations

import numpy as np


def immutable(a: np.ndarray) -> bool:
    """An array that cannot change in place: read-only, and so is the array it views (a constant of its class,
    or data handed over read-only, marked so where it is made). It may be kept by reference instead of copied
    (it may still be replaced, never written)."""
    if a.flags.writeable:
        return False
    base = a.base
    return base is None or (isinstance(base, np.ndarray) and not base.flags.writeable)
