"""The hybrid loop's feedback path for the linear stability analysis (``rthm_mj.stability``), on the exchange clock:
what the loop reads of the tower top (the rate sensors), how the rotor turns it into the desired force and the
previews (linearised), how the compensator turns those into the command, and the closed-loop matrix. Model scale,
SI, model-scale time.

* **Rate sensors** (``rate_sensor_model``): the loop reads the tower-top velocity v_k and acceleration a_k at t_k.
  ``"ideal"``: the rig's own, v = Cv x, a = Cv A x (the velocity rows of the continuous model: the acceleration
  sensor is evaluated on the state with the force lag's state, so no command feeds through; with no force lag,
  ``force_lag_s = 0``, the rig's acceleration would also see the applied force directly, which this leaves out:
  it matters only for ``preview-inverse`` with the ideal sensor, the one user of the acceleration). ``"derived"``
  (``rthm_mj.physical``, the default): the Savitzky-Golay differentiator of the displacement x_k = Cx x, v_k =
  sum_j dv_j x_{k-j} / dt, a_k = sum_j da_j x_{k-j} / dt^2 over the last ``RATE_WINDOW`` samples, with its lag
  and its gain at every frequency (against an ideal velocity sensor: gain 1.0065 and phase +0.7 deg at the 3 Hz
  tower mode, but 2.0 and -59 deg at 20 Hz, 1.9 and -74 deg at 22 Hz, where poly2's loop mode lies).
* **Rotor** (linearised, quasi-steady): f_{k+1} = -c v_k (c = dT/dV_rel at model scale), and the preview of lead L
  made at t_k (``rthm_mj.aero.preview``: the thrust L steps after f_{k+1}, the hub velocity extrapolated as the
  free oscillation at the compensator's ``preview_mode_hz``, omega) P^L_k = -c v^L_k with v^L_k = cos(omega L dt)
  v_k + sin(omega L dt) / omega a_k (the straight line v_k + L dt a_k without a mode).
* **Compensator**: ``linear_filter()`` (b, a): c_{k+1} = B/A f_{k+1}; or ``linear_lookahead()``
  (``compensation.preview_inverse_linear.LookAheadFilter``): c_{k+1} = R f_{k+1} + sum_L S_L P^L_k, over one
  denominator.

Composed, the command u_k = c_{k+1} (held over [t_k, t_k + dt)) is one multi-input filter of the raw channels
y_k = C x_k the sensors read: u = sum_r N_r(q^-1) / A(q^-1) y_r (``FeedbackPath``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from rthm_mj.physical import RATE_SENSORS, RATE_WINDOW, _differentiator


@dataclass(frozen=True)
class SensorModel:
    """v_k = sum_r sum_j vel[r][j] (C x_{k-j})_r and a_k likewise with ``acc`` (taps newest first)."""

    C: np.ndarray  # (raw channels, state)
    vel: list[np.ndarray]
    acc: list[np.ndarray]
    kind: str


def rate_sensor_model(A: np.ndarray, Cv: np.ndarray, Cx: np.ndarray, dt: float, rate_sensors: str) -> SensorModel:
    """The loop's tower-top velocity and acceleration as filters of the rig's state (see the module docstring)."""
    if rate_sensors == "ideal":
        return SensorModel(np.vstack([Cv, Cv @ A]), [np.ones(1), np.zeros(1)], [np.zeros(1), np.ones(1)], "ideal")
    if rate_sensors == "derived":
        dv, da = _differentiator(RATE_WINDOW)  # oldest .. newest
        return SensorModel(np.atleast_2d(Cx), [dv[::-1] / dt], [da[::-1] / dt**2], "derived")
    raise ValueError(f"rate_sensors must be one of {', '.join(RATE_SENSORS)}, got {rate_sensors!r}")


def ideal_velocity(Cv: np.ndarray) -> SensorModel:
    """Velocity feedback alone, v = Cv x (no acceleration): the plain delayed-velocity loop."""
    return SensorModel(np.atleast_2d(Cv), [np.ones(1)], [np.zeros(1)], "ideal velocity")


def _pad(p: np.ndarray, n: int) -> np.ndarray:
    return np.pad(np.asarray(p, float), (0, n - np.size(p)))


def _add(*polys: np.ndarray) -> np.ndarray:
    n = max(np.size(p) for p in polys)
    return sum((_pad(p, n) for p in polys), np.zeros(n))


def preview_velocity_weights(lead: int, dt: float, mode_hz: float | None) -> tuple[float, float]:
    """(alpha, beta) of the previewed hub velocity v^L = alpha v + beta a (``rthm_mj.aero.preview``), lead L steps."""
    t = lead * dt
    if mode_hz is None:
        return 1.0, t
    w = 2.0 * math.pi * float(mode_hz)
    return math.cos(w * t), math.sin(w * t) / w


@dataclass(frozen=True)
class FeedbackPath:
    """u_k = sum_r nums[r](q^-1) / den(q^-1) (C x_k)_r: the rotor, the sensors and the compensator composed."""

    C: np.ndarray
    nums: np.ndarray  # (raw channels, taps)
    den: np.ndarray


def feedback_path(compensator_filter, gain: float, sensors: SensorModel, dt: float, mode_hz=None) -> FeedbackPath:
    """Compose the rotor's linearised thrust (-gain times the hub velocity), the sensors and the compensator's
    linear description (``(b, a)`` on the desired force, or a ``LookAheadFilter``; see the module docstring)."""
    if isinstance(compensator_filter, tuple):
        b, den = compensator_filter
        hv, ha = -gain * np.asarray(b, float), np.zeros(1)
    else:
        la = compensator_filter
        den = la.a
        hv, ha = -gain * np.asarray(la.desired, float), np.zeros(1)
        for lead, s in la.preview.items():
            alpha, beta = preview_velocity_weights(lead, dt, mode_hz)
            hv = _add(hv, -gain * alpha * np.asarray(s, float))
            ha = _add(ha, -gain * beta * np.asarray(s, float))
    nums = [_add(np.convolve(hv, v), np.convolve(ha, a)) for v, a in zip(sensors.vel, sensors.acc, strict=True)]
    n = max(max(p.size for p in nums), np.size(den))
    return FeedbackPath(sensors.C, np.vstack([_pad(p, n) for p in nums]), _pad(den, n))


def loop_matrix(sampled, path: FeedbackPath) -> np.ndarray:
    """The closed-loop matrix of the sampled rig (Phi, G0, G1, N: ``x_{k+1} = Phi x_k + G0 u_{k-N} + G1
    u_{k-N-1}``) with the command u_k = ``path`` applied to C x_k. State [x_k, xi_k (the filter), u_{k-1} ..
    u_{k-N-1}]."""
    phi, g0, g1, N = sampled
    n = phi.shape[0]
    den = np.asarray(path.den, float)
    if den[0] == 0.0:
        raise ValueError("the filter's denominator must have a nonzero leading coefficient")
    C = np.atleast_2d(path.C)
    n_in = C.shape[0]
    if den.size > 1:
        # the multi-input filter as the transpose of the single-input, multi-output one (observable form)
        As, Bs, Cs, Ds = signal.tf2ss(path.nums, den)
        Ac, Bc, Cc, Dc = As.T, Cs.T, Bs.T, Ds.T  # xi (nc), inputs n_in
    else:
        Ac, Bc, Cc, Dc = np.zeros((0, 0)), np.zeros((0, n_in)), np.zeros((1, 0)), (path.nums[:, :1] / den[0]).T
    nc = Ac.shape[0]
    nb = N + 1
    size = n + nc + nb
    out = np.zeros((size, size))
    u_x = (Dc @ C)[0]  # u_k = Cc xi_k + Dc C x_k
    u_xi = Cc[0]
    if N == 0:
        out[:n, :n] = phi + np.outer(g0, u_x)
        out[:n, n : n + nc] = np.outer(g0, u_xi)
    else:
        out[:n, :n] = phi
        out[:n, n + nc + N - 1] += g0  # u_{k-N} sits at buffer slot N - 1 (slot j holds u_{k-1-j})
    out[:n, n + nc + N] += g1  # u_{k-N-1}
    if nc:
        out[n : n + nc, n : n + nc] = Ac
        out[n : n + nc, :n] = Bc @ C
    out[n + nc, :n] = u_x
    out[n + nc, n : n + nc] = u_xi
    for j in range(1, nb):
        out[n + nc + j, n + nc + j - 1] = 1.0
    return out
