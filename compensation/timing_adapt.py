"""Online estimate of the timing error between an identified loading-system model and the rig it drives.

A feedforward inverse built on an identified model is only as good as the model's timing: if the rig's delay
changes after the identification (issue 9: the transport delay 20 % shorter, 10 -> 5.5 ms), the inverse leads
the measured force by the difference and, on a thrust that is rough at the exchange rate, a 4.5 ms lead costs
more than no compensation's whole lag. The compensator knows every command it sent, so it can run its own
model on them and compare the prediction y_hat with the load cell:

    m_k = y_hat(k - s) + noise,   y_hat = model(commands sent)   (s > 0: the rig is slower than the model)

For a grid of trial shifts s (``GRID``: -2 .. 2 exchanges in quarter steps) the estimator keeps exponentially
weighted sums J(s) = sum_k lambda^(n-k) (m_k - y_hat(k - s))^2, y_hat between samples by a cubic Lagrange
interpolation; the estimate is the minimum of J, refined by the parabola through it and its neighbours
(a cross-correlation lag estimate over a sliding window, written as a least-squares misfit). No regressor holds
the measurement (y_hat comes from the commands alone), so the load-cell noise adds the same amount to every J(s)
and does not bias the minimum (no errors-in-variables bias, unlike an RLS that regresses on the noisy force).

What the compensator applies (``offset_steps``) follows the estimate slowly and only where it matters: zero
while the estimate lies within ``DEAD_BAND_STEPS`` of zero (a correct identification changes nothing), then
towards the estimate by at most ``RATE_STEPS`` per exchange, and only after ``WARMUP`` exchanges.
Pure numerics: numpy, and the same two steps compiled (``_sent_kernel``, ``_measured_kernel``: numba where it runs,
``compensation.compiled``) in the numpy path's arithmetic and order, the products by the same BLAS calls
(``tests/test_comp_preview_inverse_jit.py`` compares the two).
"""

from __future__ import annotations

import math

import numpy as np

from rthm_mj.compensation.compiled import available, njit
from rthm_mj.compensation.loading_fit import RationalModel

#: trial shifts (exchanges): +-2 covers a 20 % change of a loop delay of up to 10 exchanges (100 ms at 100 Hz)
GRID = np.linspace(-2.0, 2.0, 17)
#: time constant of the sliding window (exchanges): 2.5 s at 100 Hz, 24 s full scale. Long enough that the
#: estimate's scatter on the design rig stays far inside the dead band (measured on LC2 after the warm-up:
#: -0.009 .. +0.011 exchanges), short enough to converge within the first tenth of a 380 s test
WINDOW = 250
#: no correction before this many exchanges (the window filled once)
WARMUP = 300
#: estimates within this of zero are taken as zero: 0.15 exchanges = 1.5 ms at 100 Hz, more than 10x the scatter
#: on the design rig and below the 2-4.5 ms of a 10-20 % change of its 22 ms loop delay
DEAD_BAND_STEPS = 0.15
#: the applied correction moves by at most this per exchange (0.73 exchanges in 73 exchanges, 0.7 s)
RATE_STEPS = 0.01
#: the minimum of J is searched every this many exchanges (J changes by 1 / WINDOW per exchange: 4 % in 10)
SEARCH_EVERY = 10
#: the evaluation point lies this many exchanges behind the newest prediction, so that +-2 exchanges around it
#: are interpolated from predictions already made (none from the future)
_BACK = 3


def _lagrange_weights(x: float, nodes: np.ndarray) -> np.ndarray:
    w = np.ones(nodes.size)
    for j, xj in enumerate(nodes):
        for m, xm in enumerate(nodes):
            if m != j:
                w[j] *= (x - xm) / (xj - xm)
    return w


def _interpolation_matrix() -> np.ndarray:
    """Rows: the weights on the predictions y_hat[k-_BACK-2 .. k] (oldest first) that give y_hat at
    (k - _BACK) - s for each trial shift s of ``GRID``, from the four nodes around that point."""
    nodes = np.arange(-_BACK - 2, 1, dtype=float) + _BACK  # positions relative to the evaluation point
    W = np.zeros((GRID.size, nodes.size))
    for r, s in enumerate(GRID):
        x = -s
        lo = int(np.clip(math.floor(x) - 1, nodes[0], nodes[-1] - 3))
        idx = np.arange(lo, lo + 4) - int(nodes[0])
        W[r, idx] = _lagrange_weights(x, nodes[idx])
    return W


_W = _interpolation_matrix()


@njit
def _sent_kernel(b, a1, u, y, yh, ints, offset, command):
    """``TimingEstimator.sent``'s numpy path, compiled (the state arrays in place; ``ints``: [iu, iy, n])."""
    nb, na = b.size, a1.size
    iu = (ints[0] - 1) % nb
    ints[0] = iu
    v = command - offset
    u[iu] = v
    u[iu + nb] = v
    yv = np.dot(b, u[iu : iu + nb])
    if na:
        iy = ints[1]
        yv -= np.dot(a1, y[iy : iy + na])
        iy = (iy - 1) % na
        ints[1] = iy
        y[iy] = yv
        y[iy + na] = yv
    for j in range(yh.size - 1):
        yh[j] = yh[j + 1]
    yh[yh.size - 1] = yv + offset


def _minimum(J):
    """The trial shift at the least of the costs ``J`` (exchanges): the grid point, refined by the parabola
    through it and its two neighbours (the grid's ends as they are); the numpy path's and, compiled, the kernel's."""
    k = np.argmin(J)
    if k == 0 or k == J.size - 1:
        return GRID[k]
    den = J[k - 1] - 2.0 * J[k] + J[k + 1]
    h = GRID[1] - GRID[0]
    frac = 0.5 * (J[k - 1] - J[k + 1]) / den if den > 0.0 else 0.0
    return GRID[k] + h * min(max(frac, -0.5), 0.5)


_minimum_kernel = njit(_minimum)


@njit
def _measured_kernel(m, yh, J, r, ints, floats, value, lam, lowest, highest):
    """``TimingEstimator.measured``'s numpy path, compiled (``floats``: [estimate_steps, offset_steps]; ``r``:
    scratch of the grid's size)."""
    for j in range(m.size - 1):
        m[j] = m[j + 1]
    m[m.size - 1] = value
    mv = m[0]
    n = ints[2] + 1
    ints[2] = n
    if n <= _BACK + 2 or not math.isfinite(mv):
        return
    np.dot(_W, yh, r)
    for j in range(J.size):
        rj = mv - r[j]
        J[j] *= lam
        J[j] += rj * rj
    if n < WARMUP:
        return
    if n % SEARCH_EVERY == 0:
        floats[0] = _minimum_kernel(J)
    est = floats[0]
    target = est if abs(est) > DEAD_BAND_STEPS else 0.0
    target = min(max(target, lowest), highest)
    step = min(max(target - floats[1], -RATE_STEPS), RATE_STEPS)
    floats[1] += step


class TimingEstimator:
    """The model's prediction on the commands sent, and the timing error of the rig against it.

    Call ``sent(c)`` with every command actually sent (c_k, identification pairing of ``rthm_mj.identify``) and
    ``measured(m)`` with the load-cell reading m_k that ends the same exchange, in the order c_1, m_1, c_2, m_2,
    ... (a missing measurement: ``measured(nan)``, skipped). ``offset`` is the preload the model's deviations are
    taken about (the record's offset); the applied correction ``offset_steps`` stays within [lowest, highest].
    ``compiled``: both steps by the compiled kernels where numba runs (the same arithmetic); False: numpy."""

    def __init__(
        self, model: RationalModel, offset: float, *, lowest: float = -2.0, highest: float = 2.0, compiled=True
    ):
        self.b = np.concatenate([np.zeros(model.nk), np.asarray(model.b, float)])
        self.a1 = np.asarray(model.a, float)[1:] / float(model.a[0])
        self.b = self.b / float(model.a[0])
        self.offset = float(offset)
        self.lowest, self.highest = float(lowest), float(highest)
        self.compiled = bool(compiled) and available()
        self.reset()

    def reset(self) -> None:
        nb, na = self.b.size, self.a1.size
        self._u = np.zeros(2 * nb)  # doubled rings, newest first when read from their start index
        self._y = np.zeros(2 * max(na, 1))
        self._yh = np.zeros(_BACK + 3)  # the newest predictions, oldest first
        self._m = np.full(_BACK + 1, math.nan)  # the newest measurements, oldest first
        self._J = np.zeros(GRID.size)
        self._r = np.empty(GRID.size)
        self._lam = 1.0 - 1.0 / WINDOW
        self._ints = np.zeros(3, dtype=np.int64)  # the rings' start indices iu, iy and the readings counted n
        self._floats = np.zeros(2)  # estimate_steps, offset_steps

    @property
    def n(self) -> int:
        """Readings counted (``measured`` calls)."""
        return int(self._ints[2])

    @property
    def estimate_steps(self) -> float:
        """The latest estimate of the rig's timing error against the model (exchanges; < 0: the rig is faster)."""
        return float(self._floats[0])

    @property
    def offset_steps(self) -> float:
        """The correction applied (exchanges): follows the estimate outside the dead band, rate-limited."""
        return float(self._floats[1])

    def sent(self, command: float) -> None:
        """The command of the next exchange, as sent; advances the model's prediction by one exchange."""
        if self.compiled:
            _sent_kernel(self.b, self.a1, self._u, self._y, self._yh, self._ints, self.offset, float(command))
            return
        nb, na = self.b.size, self.a1.size
        iu = self._ints[0] = (int(self._ints[0]) - 1) % nb
        u = float(command) - self.offset
        self._u[iu] = u
        self._u[iu + nb] = u
        y = float(np.dot(self.b, self._u[iu : iu + nb]))
        if na:
            iy = int(self._ints[1])
            y -= float(np.dot(self.a1, self._y[iy : iy + na]))
            iy = self._ints[1] = (iy - 1) % na
            self._y[iy] = y
            self._y[iy + na] = y
        self._yh[:-1] = self._yh[1:]
        self._yh[-1] = y + self.offset

    def measured(self, value: float) -> None:
        """The load-cell reading that ends the exchange of the last ``sent`` command."""
        if self.compiled:
            _measured_kernel(
                self._m, self._yh, self._J, self._r, self._ints, self._floats, float(value), self._lam,
                self.lowest, self.highest,
            )  # fmt: skip
            return
        self._m[:-1] = self._m[1:]
        self._m[-1] = value
        m = self._m[0]  # the reading _BACK exchanges ago: its neighbourhood +-2 is predicted
        self._ints[2] += 1
        n = int(self._ints[2])
        if n <= _BACK + 2 or not math.isfinite(m):
            return
        r = m - _W @ self._yh
        self._J *= self._lam
        self._J += r * r
        if n < WARMUP:
            return
        if n % SEARCH_EVERY == 0:
            self._floats[0] = _minimum(self._J)
        est = float(self._floats[0])
        target = est if abs(est) > DEAD_BAND_STEPS else 0.0
        target = min(max(target, self.lowest), self.highest)
        step = min(max(target - float(self._floats[1]), -RATE_STEPS), RATE_STEPS)
        self._floats[1] += step
