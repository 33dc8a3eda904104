"""A full-field wind container: u, v, w on a regular y-z grid at regular times, and its sampling.

Coordinates (full scale, SI), as TurbSim and OpenFAST InflowWind use them: x downwind, z up (m above
ground / still water), y lateral, positive to the left looking downwind (right-handed). The grid's first
column is at y = -W/2 and its first row at the grid bottom, the order of a TurbSim .bts file.

Frozen turbulence (Taylor), as InflowWind: the grid is a y-z plane on the tower axis (x = 0) carried downwind
with the mean speed ``mean_mps``, so a point at x sees at time t the data time t + (x0 - x) / mean_mps (x0
below). Blade elements sample it at their (x, y, z) positions (``rotor_geometry.ElementPoints``); without x the
point is taken at x = 0.

Time outside the record follows InflowWind's grid-field rules (IfW_FlowField.f90, GetBoundsT):
- a periodic field (what a spectral generator makes; TurbSim .bts FileID 8) wraps around with period
  ``nt * dt_s``, interpolating between the last and the first sample; x0 = 0;
- a non-periodic field (FileID 7) is read with InflowWind's time shift x0 = W/2: at t = 0 a point on the
  tower axis sees the slice half a grid width downstream, i.e. the data time ``t + (W/2) / mean_mps``
  (``time_offset_s``).
  Data time is allowed up to one step past the last sample (linear extrapolation of the last interval,
  as InflowWind); before 0 or beyond that is an error.
Points outside the grid are an error, as in InflowWind without ``BoxExceedAllow`` (a tolerance of 1e-6
grid cells absorbs round-off at the edges). Tower points of a .bts file are kept for writing back but
not used for sampling.
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.aero.arrays import immutable

from ._checks import finite_in
from .gather import gather_into, gather_x3_into, gather_x_into

#: Round-off allowed at grid edges, in grid cells (InflowWind uses a similar GridTol).
_EDGE_TOL = 1e-6


def _uniform_axis(name: str, values) -> tuple[np.ndarray, float, float]:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(f"{name} must be a 1-D array of at least 2 grid coordinates, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    step = (arr[-1] - arr[0]) / (arr.size - 1)
    if not step > 0:
        raise ValueError(f"{name} must be strictly increasing")
    # Bilinear sampling indexes the grid arithmetically, so the spacing must be uniform.
    if np.max(np.abs(np.diff(arr) - step)) > 1e-6 * step:
        raise ValueError(f"{name} must be uniformly spaced")
    arr = arr.copy()
    arr.flags.writeable = False
    return arr, float(arr[0]), float(step)


class WindField:
    """Turbulent full-field wind, full scale, SI.

    Parameters
    ----------
    u, v, w : arrays (nt, ny, nz), m/s — longitudinal (along x, total: mean + turbulence), lateral, vertical;
        copied, except an array that is read-only with the array it views (``rthm_mj.aero.arrays.immutable``: the
        generator's own, handed over), which is kept.
    y_m : (ny,) lateral grid coordinates, m, increasing (positive to the left looking downwind).
    z_m : (nz,) heights of the grid rows, m above ground/still water, increasing.
    dt_s : time step of the record, s.
    hub_height_m : hub height, m (the reference height of the mean speed).
    mean_mps : mean hub-height wind speed, m/s (TurbSim's UHub; the advection speed for the time shift).
    periodic : True if the record is one period of a periodic signal (wraps around in time).
    description : free text kept in the .bts header.
    tower_uvw : optional (nt, n_tower, 3) tower-point velocities from a .bts file (kept, not sampled).
    bts_scaling : optional (slopes(3), offsets(3)) of the int16 quantisation the data came from; reused by
        ``write_bts`` so that a file read and written again is byte-identical.
    meta : optional dict of generator metadata (seed, spectra constants, scale factors...).
    """

    def __init__(
        self,
        u,
        v,
        w,
        y_m,
        z_m,
        dt_s,
        hub_height_m,
        mean_mps,
        *,
        periodic=True,
        description="",
        tower_uvw=None,
        bts_scaling=None,
        meta=None,
    ):
        self.dt_s = finite_in("dt_s", dt_s, 0.0, None, lo_open=True)
        self.hub_height_m = finite_in("hub_height_m", hub_height_m, 0.0, None, lo_open=True)
        self.mean_mps = finite_in("mean_mps", mean_mps, 0.0, None, lo_open=True)
        self.y_m, self._y0, self._dy = _uniform_axis("y_m", y_m)
        self.z_m, self._z0, self._dz = _uniform_axis("z_m", z_m)
        ny, nz = self.y_m.size, self.z_m.size
        comps = []
        for name, arr in (("u", u), ("v", v), ("w", w)):
            a = np.ascontiguousarray(arr, dtype=float)
            if a.ndim != 3 or a.shape[1:] != (ny, nz) or a.shape[0] < 2:
                raise ValueError(f"{name} must have shape (nt >= 2, ny={ny}, nz={nz}), got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} contains non-finite values (NaN or inf)")
            if comps and a.shape != comps[0].shape:
                raise ValueError(f"{name} has shape {a.shape}, but u has {comps[0].shape}")
            if a is arr and not immutable(a):
                a = a.copy()
            a.flags.writeable = False
            comps.append(a)
        self.u, self.v, self.w = comps
        self.nt = self.u.shape[0]
        self.ny, self.nz = ny, nz
        self.periodic = bool(periodic)
        self.description = str(description)
        self.meta = dict(meta or {})
        self.tower_uvw = None
        if tower_uvw is not None:
            t = np.ascontiguousarray(tower_uvw, dtype=float)
            if t.ndim != 3 or t.shape[0] != self.nt or t.shape[2] != 3 or not np.all(np.isfinite(t)):
                raise ValueError(f"tower_uvw must be finite with shape (nt={self.nt}, n_tower, 3), got {t.shape}")
            t.flags.writeable = False
            self.tower_uvw = t
        self.bts_scaling = None
        if bts_scaling is not None:
            slopes, offsets = (np.asarray(x, dtype=np.float32).reshape(3) for x in bts_scaling)
            self.bts_scaling = (slopes, offsets)
        # InflowWind's time shift (see module docstring).
        half_width = 0.5 * (self.y_m[-1] - self.y_m[0])
        self.time_offset_s = 0.0 if self.periodic else half_width / self.mean_mps
        self.duration_s = self.nt * self.dt_s if self.periodic else (self.nt - 1) * self.dt_s
        # Flat (nt, ny*nz) views for fast gathering; y-major so index = iy * nz + iz.
        self._flat = {c: a.reshape(self.nt, ny * nz) for c, a in zip("uvw", comps, strict=True)}
        self._grid_args = (self._y0, self._dy, self._z0, self._dz, ny, nz, _EDGE_TOL)  # for the compiled gathers
        self._uvw_flat = tuple(self._flat[c] for c in "uvw")
        self._hub_record = None  # hub-point u record, built on first hub_u call

    # Aliases used in docs/interfaces.md.
    @property
    def y(self) -> np.ndarray:
        return self.y_m

    @property
    def z(self) -> np.ndarray:
        return self.z_m

    def __repr__(self) -> str:
        return (
            f"WindField(nt={self.nt}, ny={self.ny}, nz={self.nz}, dt_s={self.dt_s:g}, "
            f"mean_mps={self.mean_mps:g}, hub_height_m={self.hub_height_m:g}, periodic={self.periodic})"
        )

    # ------------------------------------------------------------------ sampling
    def _time_index(self, t_s: float) -> tuple[int, int, float]:
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        n = self.nt
        if self.periodic:
            tt = (t / self.dt_s) % n
            i0 = int(tt)
            if i0 >= n:  # t just below a whole period can round to n
                i0, tt = 0, 0.0
            return i0, (i0 + 1) % n, tt - i0
        tt = (t + self.time_offset_s) / self.dt_s
        if tt < -_EDGE_TOL or tt > n:
            lo = -self.time_offset_s
            raise ValueError(
                f"t_s = {t:g} s is outside the non-periodic wind record: allowed "
                f"[{lo:g}, {lo + n * self.dt_s:g}] s (data time = t_s + {self.time_offset_s:g} s)"
            )
        i0 = min(max(int(math.floor(tt)), 0), n - 2)
        return i0, i0 + 1, tt - i0

    def _time_steps(self, t_s: float, x_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per point: the two bounding record indices and the weight of the second, for points at x_m.

        InflowWind (IfW_FlowField.f90, GetBoundsT): a point at x sees the data time
        t + (x0 - x) / mean_mps, x0 = 0 for a periodic field and half the grid width otherwise."""
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        x = np.asarray(x_m, dtype=float).ravel()
        if not np.all(np.isfinite(x)):
            raise ValueError("x_m must be finite")
        n = self.nt
        tt = (t + self.time_offset_s - x / self.mean_mps) / self.dt_s
        if self.periodic:
            tt = np.mod(tt, n)
            i0 = tt.astype(np.intp)
            wrap = i0 >= n  # a data time just below a whole period can round to n
            if wrap.any():
                i0[wrap] = 0
                tt[wrap] = 0.0
            return i0, np.where(i0 + 1 == n, 0, i0 + 1), tt - i0
        if tt.size and (tt.min() < -_EDGE_TOL or tt.max() > n):
            bad = x[np.argmax(np.maximum(-tt, tt - n))]
            lo = -self.time_offset_s + bad / self.mean_mps
            raise ValueError(
                f"t_s = {t:g} s at x_m = {bad:g} m is outside the non-periodic wind record: allowed "
                f"[{lo:g}, {lo + n * self.dt_s:g}] s (data time = t_s + {self.time_offset_s:g} s - x_m / "
                f"{self.mean_mps:g} m/s)"
            )
        i0 = np.clip(np.floor(tt).astype(np.intp), 0, n - 2)
        return i0, i0 + 1, tt - i0

    def _sample(self, comps: str, t_s: float, y_m, z_m, x_m=None) -> list[np.ndarray]:
        """The components named in ``comps`` (e.g. "u" or "uvw") at the points, located once."""
        y = np.asarray(y_m, dtype=float)
        z = np.asarray(z_m, dtype=float)
        if y.shape != z.shape:
            raise ValueError(f"y_m and z_m must have the same shape, got {y.shape} and {z.shape}")
        # the compiled gathers (same arithmetic); None where numba is missing or a point is outside the grid or
        # the record (the numpy path below then says which)
        if x_m is None:
            i0, i1, a = self._time_index(t_s)
            fast = [gather_into(self._flat[c], i0, i1, a, y.ravel(), z.ravel(), *self._grid_args) for c in comps]
        else:
            if np.shape(x_m) != y.shape:
                raise ValueError(f"x_m must have the shape of y_m {y.shape}, got {np.shape(x_m)}")
            xr = np.asarray(x_m, dtype=float).ravel()
            t = float(t_s)
            args = (t, self.time_offset_s, self.mean_mps, self.dt_s, self.periodic, xr, y.ravel(), z.ravel())
            if comps == "uvw":  # the rotor's every step: the three at once, each point located once
                both = gather_x3_into(self._uvw_flat, *args, *self._grid_args)
                fast = [None] if both is None else list(both)
            else:
                fast = [gather_x_into(self._flat[c], *args, *self._grid_args) for c in comps]
        if fast[0] is not None:
            return [f.reshape(y.shape) for f in fast]
        if x_m is not None:
            i0, i1, a = self._time_steps(t_s, x_m)
        fy = (y.ravel() - self._y0) / self._dy
        fz = (z.ravel() - self._z0) / self._dz
        if fy.size:
            ny, nz = self.ny, self.nz
            if not (fy.min() >= -_EDGE_TOL and fy.max() <= ny - 1 + _EDGE_TOL):
                bad = y.ravel()[np.argmax(np.abs(fy - 0.5 * (ny - 1)))]
                raise ValueError(
                    f"y_m = {bad:g} m is outside the wind grid: allowed [{self.y_m[0]:g}, {self.y_m[-1]:g}] m"
                )
            if not (fz.min() >= -_EDGE_TOL and fz.max() <= nz - 1 + _EDGE_TOL):
                bad = z.ravel()[np.argmax(np.abs(fz - 0.5 * (nz - 1)))]
                raise ValueError(
                    f"z_m = {bad:g} m is outside the wind grid: allowed [{self.z_m[0]:g}, {self.z_m[-1]:g}] m"
                )
        iy = np.clip(fy.astype(np.intp), 0, self.ny - 2)  # fy >= -tol, so truncation == floor here
        iz = np.clip(fz.astype(np.intp), 0, self.nz - 2)
        by = fy - iy
        bz = fz - iz
        k = iy * self.nz + iz
        if x_m is not None:
            nyz = self.ny * self.nz
            k0 = i0 * nyz + k
            k1 = i1 * nyz + k
        out = []
        for comp in comps:
            data = self._flat[comp]
            if x_m is None:
                s0 = data[i0]
                # Linear in time on the ny*nz slice (small: 169 values), then bilinear in (y, z).
                s = s0 + a * (data[i1] - s0) if a else s0
                c00 = s[k]
                c01 = s[k + 1]
                c10 = s[k + self.nz]
                c11 = s[k + self.nz + 1]
            else:
                # Each point has its own data time: linear in time at the four corners (trilinear, as InflowWind).
                flat = data.ravel()
                corners = []
                for off in (0, 1, self.nz, self.nz + 1):
                    c0 = flat[k0 + off]
                    corners.append(c0 + a * (flat[k1 + off] - c0))
                c00, c01, c10, c11 = corners
            low = c00 + bz * (c01 - c00)
            high = c10 + bz * (c11 - c10)
            out.append((low + by * (high - low)).reshape(y.shape))
        return out

    def u_at(self, t_s: float, y_m, z_m, x_m=None) -> np.ndarray:
        """Longitudinal wind speed (m/s, full scale) at time ``t_s`` (s) and positions (y_m, z_m) (m).

        ``x_m``: optional downwind position of each point from the tower axis (m, shape of ``y_m``); the
        frozen field is advected with ``mean_mps`` (InflowWind): a point at x sees the data a point at
        x = 0 sees x / mean_mps later. Default: every point at x = 0.
        Linear in time, bilinear in (y, z); returns an array of the shape of ``y_m``."""
        return self._sample("u", t_s, y_m, z_m, x_m)[0]

    def v_at(self, t_s: float, y_m, z_m, x_m=None) -> np.ndarray:
        """Lateral wind speed (m/s), sampled as ``u_at``."""
        return self._sample("v", t_s, y_m, z_m, x_m)[0]

    def w_at(self, t_s: float, y_m, z_m, x_m=None) -> np.ndarray:
        """Vertical wind speed (m/s), sampled as ``u_at``."""
        return self._sample("w", t_s, y_m, z_m, x_m)[0]

    def uvw_at(self, t_s: float, y_m, z_m, x_m=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, v, w) (m/s) sampled as ``u_at``, the points located once (what a rotor needs every step)."""
        u, v, w = self._sample("uvw", t_s, y_m, z_m, x_m)
        return u, v, w

    def hub_u(self, t_s: float) -> float:
        """Longitudinal wind speed (m/s) at the hub point (y = 0, z = hub height) at time ``t_s``.

        Same value as ``u_at(t_s, [0], [hub_height_m])`` (bilinear in space, linear in time), from a
        cached hub record so that it costs a few microseconds."""
        if self._hub_record is None:
            self._hub_record = self.hub_series("u")
        i0, i1, a = self._time_index(t_s)
        h = self._hub_record
        return float(h[i0] + a * (h[i1] - h[i0]))

    # ------------------------------------------------------------------ statistics
    def hub_series(self, comp: str = "u") -> np.ndarray:
        """The record of one component at the hub point, one value per stored time step (m/s)."""
        if comp not in self._flat:
            raise ValueError(f"comp must be one of 'u', 'v', 'w', got {comp!r}")
        fy = (0.0 - self._y0) / self._dy
        fz = (self.hub_height_m - self._z0) / self._dz
        if not (-_EDGE_TOL <= fy <= self.ny - 1 + _EDGE_TOL and -_EDGE_TOL <= fz <= self.nz - 1 + _EDGE_TOL):
            raise ValueError(f"the hub point (0, {self.hub_height_m:g}) m is outside the wind grid")
        iy = min(max(int(fy), 0), self.ny - 2)
        iz = min(max(int(fz), 0), self.nz - 2)
        by, bz = fy - iy, fz - iz
        a = getattr(self, comp)
        low = a[:, iy, iz] + bz * (a[:, iy, iz + 1] - a[:, iy, iz])
        high = a[:, iy + 1, iz] + bz * (a[:, iy + 1, iz + 1] - a[:, iy + 1, iz])
        return low + by * (high - low)

    def hub_stats(self) -> dict:
        """Hub-point sample statistics of the record: mean and std of u, TI in percent, v/w std ratios."""
        u = self.hub_series("u")
        mean = float(np.mean(u))
        std_u = float(np.std(u))
        std_v = float(np.std(self.hub_series("v")))
        std_w = float(np.std(self.hub_series("w")))
        return {
            "mean_mps": mean,
            "std_mps": std_u,
            # None (not NaN) where a ratio is undefined: a calm or laminar record.
            "ti_percent": 100.0 * std_u / mean if mean > 0 else None,
            "sigma_v_over_u": std_v / std_u if std_u > 0 else None,
            "sigma_w_over_u": std_w / std_u if std_u > 0 else None,
        }
