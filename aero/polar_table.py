"""All airfoil polars of a rotor on one common angle-of-attack grid, for vectorised lookup at every element.

The common grid is the union of the files' angles, so linear interpolation on it reproduces each file's own
piecewise-linear polar exactly (AeroDyn ``InterpOrd = 1``). Each blade node uses the one airfoil its BlAFID names,
as AeroDyn assigns them (no blending between stations).
"""

from __future__ import annotations

import numpy as np


class PolarTable:
    def __init__(self, polars):
        if not polars:
            raise ValueError("at least one airfoil polar is required")
        grid = np.unique(np.concatenate([np.radians(p.alpha_deg) for p in polars]))
        self.alpha_rad = grid
        self.n_grid = grid.size
        self.cl = np.concatenate([np.interp(grid, np.radians(p.alpha_deg), p.cl) for p in polars])
        self.cd = np.concatenate([np.interp(grid, np.radians(p.alpha_deg), p.cd) for p in polars])

    def row_offsets(self, af_index: np.ndarray) -> np.ndarray:
        """Flat offset of each element's airfoil row (af_index * n_grid)."""
        return np.asarray(af_index, dtype=np.intp) * self.n_grid

    def lookup(self, alpha_rad: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cl, cd) at ``alpha_rad`` (any real angle, wrapped to [-pi, pi)) for elements with airfoil ``offsets``."""
        a = np.mod(alpha_rad + np.pi, 2.0 * np.pi) - np.pi
        g = self.alpha_rad
        j = np.clip(np.searchsorted(g, a, side="right") - 1, 0, self.n_grid - 2)
        g0 = g[j]
        w = (a - g0) / (g[j + 1] - g0)
        k = offsets + j
        cl0 = self.cl[k]
        cd0 = self.cd[k]
        return cl0 + w * (self.cl[k + 1] - cl0), cd0 + w * (self.cd[k + 1] - cd0)
