"""Delay compensators for force-controlled hybrid tests: pure discrete-time numerics (numpy/scipy; the adaptive
compensator's per-exchange work also compiled by numba where it runs, ``rls_jit``, its numpy path the reference).

A lab can call these from its own loop; nothing here knows MuJoCo, aerodynamics or scaling.
Timing convention: ``command(desired_next=f(i+1), measured=m(i)) -> c(i+1)``; see compensation.base.
"""

from rthm_mj.compensation.adaptive import AdaptiveCompensator, PaperAdaptiveCompensator, regression_rows, schur_stable
from rthm_mj.compensation.atsc import ATSCCompensator
from rthm_mj.compensation.base import Compensator
from rthm_mj.compensation.factory import make_compensator
from rthm_mj.compensation.loading import FirstOrderLag, FractionalDelay, LoadingSystem, MeasurementNoise, SecondOrderLag
from rthm_mj.compensation.none import NoCompensation
from rthm_mj.compensation.polynomial import PolynomialCompensator, lagrange_extrapolation_coefficients, noise_gain
from rthm_mj.compensation.preview_inverse import PreviewInverseCompensator
from rthm_mj.compensation.registry import NAMES, REGISTRY
from rthm_mj.compensation.rls import RecursiveLeastSquares, offline_start

__all__ = [
    "ATSCCompensator",
    "AdaptiveCompensator",
    "Compensator",
    "FirstOrderLag",
    "FractionalDelay",
    "LoadingSystem",
    "MeasurementNoise",
    "NAMES",
    "REGISTRY",
    "NoCompensation",
    "PaperAdaptiveCompensator",
    "PolynomialCompensator",
    "PreviewInverseCompensator",
    "RecursiveLeastSquares",
    "SecondOrderLag",
    "lagrange_extrapolation_coefficients",
    "make_compensator",
    "noise_gain",
    "offline_start",
    "regression_rows",
    "schur_stable",
]
