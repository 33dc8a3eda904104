"""Compiled gathers of the wind at many points (numba, ``rthm_mj.aero.compiled``), the same arithmetic as
``WindField._sample``'s numpy path, which stays the reference (``tests/test_aero_jit.py`` compares them bit for
bit): bilinear in (y, z) and linear in time, either at one data time for every point (``gather``) or at each
point's own data time t + (x0 - x) / U (``gather_x``, InflowWind's advection; trilinear). ``gather_x3`` samples
u, v and w at once, each point located once (what the rotor needs every step).

The interpolation itself is one inner function (``_cell``: the grid cell and weights of a point; ``_blend``: the
value there), shared by all three. ``RTHM_MJ_NUMBA=0`` or numba missing: the gathers are None and the numpy path
runs."""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.aero.compiled import available, njit


@njit
def _cell(ym, zm, y0, dy, z0, dz, ny, nz, tol):
    """(k, by, bz) of a point: the flat index (iy * nz + iz) of its cell's lower corner and its weights in the
    cell; k = -1 where the point is outside the grid by more than ``tol`` cells."""
    fy = (ym - y0) / dy
    fz = (zm - z0) / dz
    if not (fy >= -tol and fy <= ny - 1 + tol and fz >= -tol and fz <= nz - 1 + tol):
        return -1, 0.0, 0.0
    iy = min(max(int(fy), 0), ny - 2)
    iz = min(max(int(fz), 0), nz - 2)
    return iy * nz + iz, fy - iy, fz - iz


@njit
def _blend(data, i0, i1, a, k, by, bz, nz):
    """``data`` (nt, ny * nz) at the cell (k, by, bz), linear in time between rows i0, i1 with weight ``a`` (row
    i0 alone where a == 0, as the numpy path), then bilinear in z and y."""
    if a != 0.0:
        c00 = data[i0, k] + a * (data[i1, k] - data[i0, k])
        c01 = data[i0, k + 1] + a * (data[i1, k + 1] - data[i0, k + 1])
        c10 = data[i0, k + nz] + a * (data[i1, k + nz] - data[i0, k + nz])
        c11 = data[i0, k + nz + 1] + a * (data[i1, k + nz + 1] - data[i0, k + nz + 1])
    else:
        c00 = data[i0, k]
        c01 = data[i0, k + 1]
        c10 = data[i0, k + nz]
        c11 = data[i0, k + nz + 1]
    low = c00 + bz * (c01 - c00)
    high = c10 + bz * (c11 - c10)
    return low + by * (high - low)


@njit
def _time_at(t, offset, mean, dt, periodic, xm, n, tol):
    """(i0, i1, a) of a point at ``xm``: data time (t + offset - x / mean) / dt (``WindField._time_steps``);
    i0 = -1 where it is not finite or (non-periodic field) outside the record."""
    tt = (t + offset - xm / mean) / dt
    if not math.isfinite(tt):  # a non-finite time or x: the numpy path names it
        return -1, 0, 0.0
    if periodic:
        tt = tt % n
        i0 = int(tt)
        if i0 >= n:
            i0 = 0
            tt = 0.0
        i1 = 0 if i0 + 1 == n else i0 + 1
    else:
        if tt < -tol or tt > n:
            return -1, 0, 0.0
        i0 = min(max(int(math.floor(tt)), 0), n - 2)
        i1 = i0 + 1
    return i0, i1, tt - i0


def _gather(data, i0, i1, a, y, z, y0, dy, z0, dz, ny, nz, tol, out):
    """Sample ``data`` (nt, ny * nz; y-major) at time weight ``a`` between rows i0, i1 and points (y, z) into
    ``out``. Returns -1 when every point is inside the grid (within ``tol`` cells), else the index of the first
    point outside (nothing else is then guaranteed about ``out``)."""
    for m in range(y.size):
        k, by, bz = _cell(y[m], z[m], y0, dy, z0, dz, ny, nz, tol)
        if k < 0:
            return m
        out[m] = _blend(data, i0, i1, a, k, by, bz, nz)
    return -1


def _gather_x(data, t, offset, mean, dt, periodic, x, y, z, y0, dy, z0, dz, ny, nz, tol, out):
    """As ``_gather`` with each point's own data time (``_time_at``). Returns -1, or the index of the first
    point outside the grid, or -2 - m for the first point m outside the record (non-periodic) or not finite."""
    n = data.shape[0]
    for m in range(y.size):
        i0, i1, a = _time_at(t, offset, mean, dt, periodic, x[m], n, tol)
        if i0 < 0:
            return -2 - m
        k, by, bz = _cell(y[m], z[m], y0, dy, z0, dz, ny, nz, tol)
        if k < 0:
            return m
        out[m] = _blend(data, i0, i1, a, k, by, bz, nz)
    return -1


def _gather_x3(u, v, w, t, offset, mean, dt, periodic, x, y, z, y0, dy, z0, dz, ny, nz, tol, out):
    """``_gather_x`` of three components (same grid and record) into ``out`` (3, n), each point located once."""
    n = u.shape[0]
    for m in range(y.size):
        i0, i1, a = _time_at(t, offset, mean, dt, periodic, x[m], n, tol)
        if i0 < 0:
            return -2 - m
        k, by, bz = _cell(y[m], z[m], y0, dy, z0, dz, ny, nz, tol)
        if k < 0:
            return m
        out[0, m] = _blend(u, i0, i1, a, k, by, bz, nz)
        out[1, m] = _blend(v, i0, i1, a, k, by, bz, nz)
        out[2, m] = _blend(w, i0, i1, a, k, by, bz, nz)
    return -1


if available():
    gather = njit(_gather)
    gather_x = njit(_gather_x)
    gather_x3 = njit(_gather_x3)
else:  # pragma: no cover
    gather = gather_x = gather_x3 = None


def gather_into(data, i0, i1, a, y, z, y0, dy, z0, dz, ny, nz, tol) -> np.ndarray | None:
    """``gather`` on flat float64 points; None where a point is outside the grid (the caller's numpy path then
    names it) or numba is unavailable."""
    if gather is None:
        return None
    out = np.empty(y.size)
    if gather(data, i0, i1, float(a), y, z, y0, dy, z0, dz, ny, nz, tol, out) != -1:
        return None
    return out


def gather_x_into(data, t, offset, mean, dt, periodic, x, y, z, y0, dy, z0, dz, ny, nz, tol) -> np.ndarray | None:
    """``gather_x`` on flat float64 points; None where a point is outside the grid or the record (the caller's
    numpy path then names it) or numba is unavailable."""
    if gather_x is None:
        return None
    out = np.empty(y.size)
    if gather_x(data, t, offset, mean, dt, bool(periodic), x, y, z, y0, dy, z0, dz, ny, nz, tol, out) != -1:
        return None
    return out


def gather_x3_into(uvw, t, offset, mean, dt, periodic, x, y, z, y0, dy, z0, dz, ny, nz, tol) -> np.ndarray | None:
    """``gather_x3`` of the three flat components ``uvw`` = (u, v, w): a (3, n) array, or None as
    ``gather_x_into``."""
    if gather_x3 is None:
        return None
    out = np.empty((3, y.size))
    u, v, w = uvw
    if gather_x3(u, v, w, t, offset, mean, dt, bool(periodic), x, y, z, y0, dy, z0, dz, ny, nz, tol, out) != -1:
        return None
    return out
