"""The adaptive compensator pinned to the numbers of main before its compiled per-exchange kernels
(``compensation.rls_jit``, commit 61a4b33): both estimators and every parameter path (prefilter, trace bound,
Lagrange/LS predictor, measured-feedback law, frozen, no identification, the literal paper form, a longer lead),
run by the compiled kernels and by the numpy path, against tests/data/adaptive_pins_61a4b33.npz, which ``record``
wrote on that commit (``python tests/test_comp_adaptive_pinned.py``).

The kernels do the numpy path's arithmetic in its order, with the same BLAS calls for the products: on the machine
that recorded the pins both paths reproduce them bit for bit; on another CPU, BLAS may sum the small products in
another order, so the commands and logged estimates are held to 1e-12 relative here (the brief of issue 12).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, lfilter

from rthm_mj.compensation import LoadingSystem, make_compensator, rls_jit

PINS = Path(__file__).parent / "data" / "adaptive_pins_61a4b33.npz"
DT, TAU, N = 0.01, 0.022, 700
REL = 1e-12  # see module docstring

#: name -> (compensator, parameters); "identification": None runs it without a record
CASES = {
    "ls": ("adaptive", {"estimator": "ls"}),
    "iv": ("adaptive", {"estimator": "iv"}),
    "iv_prefilter": ("adaptive", {"estimator": "iv", "prefilter_hz": 8.0}),
    "ls_prefilter_trace": (
        "adaptive",
        {"prefilter_hz": 8.0, "prefilter_order": 1, "trace_factor": 0.05, "forgetting": 0.95},
    ),
    "iv_trace": ("adaptive", {"estimator": "iv", "trace_factor": 0.05, "forgetting": 0.95}),
    "ls_lagrange_window": ("adaptive", {"predictor": "lagrange", "predictor_window": 5, "predictor_order": 2}),
    "measured": ("adaptive", {"past_output": "measured", "forgetting": 0.99}),
    "frozen": ("adaptive", {"adapt": False}),
    "no_identification": ("adaptive", {"identification": None, "ar_warmup": 20, "ar_order": 2}),
    "iv_no_identification": ("adaptive", {"estimator": "iv", "identification": None, "p": 1, "q": 2}),
    "paper": ("adaptive-paper", {}),
    "lead3_p3": ("adaptive", {"lead": 3, "p": 3, "q": 2, "stability_radius": 0.9, "ar_order": 6}),
}


def _band(n, f_hz, seed, mean, std):
    b, a = butter(2, 2 * f_hz * DT)
    x = lfilter(b, a, np.random.default_rng(seed).standard_normal(n + 1000))[1000:]
    return mean + std * x / x.std()


def _loading():
    return LoadingSystem(DT, TAU, lag=("first", 0.015), noise_std=2e3, seed=5)


def run_case(key, **extra):
    """(commands, estimates every 25th exchange) of a case in an open loop with a noisy lagged loading system
    (``extra``: more parameters of the compensator)."""
    name, kw = CASES[key]
    kw = {**kw, **extra}
    ident = None
    if kw.pop("identification", True) is not None:
        c = _band(1500, 5.0, 11, 7e5, 1e5)
        rig = _loading()
        ident = (c, np.array([rig.step(v) for v in c]))
    comp = make_compensator(name, dt=DT, tau=TAU, identification=ident, **kw)
    desired = _band(N, 1.5, 3, 7e5, 1.5e5) + 4e4 * np.sin(2 * np.pi * 0.3 * DT * np.arange(N))
    rig = _loading()
    m = desired[0]
    cs, est = np.empty(N), []
    with warnings.catch_warnings(), np.errstate(all="ignore"):  # the paper form diverges (its guards work)
        warnings.simplefilter("ignore")
        for k, f in enumerate(desired):
            cs[k] = comp.command(f, m)
            m = rig.step(cs[k])
            if k % 25 == 0:
                est.append(list(comp.estimates.values()))
    return cs, np.array(est)


def record(path=PINS):
    out = {}
    for key in CASES:
        out[f"{key}/commands"], out[f"{key}/estimates"] = run_case(key)
    np.savez_compressed(path, **out)


def _close(got, want):
    with np.errstate(all="ignore"):
        bad = ~((got == want) | (np.isnan(got) & np.isnan(want)) | (np.abs(got - want) <= REL * np.abs(want)))
    return int(np.count_nonzero(bad))


@pytest.fixture(scope="module")
def pins():
    return dict(np.load(PINS))


@pytest.mark.parametrize("path", ["compiled", "numpy", "compiled=False"])
@pytest.mark.parametrize("key", list(CASES))
def test_adaptive_reproduces_main(pins, key, path, monkeypatch):
    """``numpy``: numba's kernels gone (as with RTHM_MJ_NUMBA=0); ``compiled=False``: the compensator's own switch
    to its numpy path (what ``cost_rows`` times as the default before issue 9)."""
    if path == "compiled" and rls_jit.KERNELS is None:
        pytest.skip("numba switched off (RTHM_MJ_NUMBA=0): the numpy path runs alone")
    if path == "numpy":
        monkeypatch.setattr(rls_jit, "KERNELS", None)
    cs, est = run_case(key, **({"compiled": False} if path == "compiled=False" else {}))
    assert _close(cs, pins[f"{key}/commands"]) == 0
    assert _close(est, pins[f"{key}/estimates"]) == 0


def test_compiled_false_runs_the_numpy_path_alone_and_is_checked():
    ls = make_compensator("adaptive", dt=DT, tau=TAU, estimator="ls", compiled=False)
    assert ls._kernels is None and ls._rls._kernel is None and ls._ar._kernel is None
    iv = make_compensator("adaptive", dt=DT, tau=TAU, estimator="iv", compiled=False)
    assert iv._kernels is None and iv._rls._kernels is None and iv._rls.ls._kernel is None
    with pytest.raises(ValueError, match="compiled must be true or false"):
        make_compensator("adaptive", dt=DT, tau=TAU, compiled="no")


def test_cases_reach_the_guards(pins):
    """The pins cover the guards the kernels reproduce: trace clipping (ls and iv), covariance restarts, NPZ-ignore."""
    names = list(make_compensator("adaptive", dt=DT, tau=TAU).estimates)
    last = {k: dict(zip(names, pins[f"{k}/estimates"][-1], strict=True)) for k in ("ls_prefilter_trace", "iv_trace")}
    assert last["ls_prefilter_trace"]["n_trace_clips"] > 100 and last["iv_trace"]["n_trace_clips"] > 100
    paper = dict(zip(names, pins["paper/estimates"][-1], strict=True))
    assert paper["n_covariance_resets"] > 100
    assert dict(zip(names, pins["iv/estimates"][-1], strict=True))["n_unstable"] > 0


if __name__ == "__main__":
    record(Path(sys.argv[1]) if len(sys.argv) > 1 else PINS)
