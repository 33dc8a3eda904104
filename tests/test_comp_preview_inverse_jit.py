"""The compiled per-exchange step of preview-inverse (``_step_kernel``) and of its timing estimator
(``timing_adapt._sent_kernel``, ``_measured_kernel``) against the numpy paths they replace: the same commands, the
same estimates, the same state, on a rig whose timing moved (so the correction runs), with the preview refreshed
at several leads, without a preview, with non-finite inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from loading_models import FirRig, rig_like_model, shifted_pulse

from rthm_mj.compensation import preview_inverse as pi
from rthm_mj.compensation import timing_adapt as ta
from rthm_mj.compensation.compiled import available
from rthm_mj.compensation.loading_fit import RationalModel, mls

needs_numba = pytest.mark.skipif(not available(), reason="RTHM_MJ_NUMBA=0: the numpy path runs alone")

DT = 0.01
F0 = 0.9  # preload (N)
#: the kernels do the numpy path's arithmetic in its order and the products by the same BLAS calls (ddot, dgemv):
#: bit for bit where numba's BLAS (scipy's) picks numpy's kernels, as on the machines this was written on; a BLAS
#: that sums a product in another order differs by round-off, ~1e-16 per product, well inside this
RTOL = 1e-12


def _model() -> RationalModel:
    return rig_like_model(DT)


def _Rig(advance: float, noise: float = 0.002, seed: int = 3) -> FirRig:
    """Command c_k -> load cell m_k through the model's pulse response made faster by ``advance`` exchanges."""
    return FirRig(shifted_pulse(_model(), advance), F0, noise, seed)


def _desired(n: int, seed: int = 2) -> np.ndarray:
    t = np.arange(n) * DT
    rough = np.random.default_rng(seed).standard_normal(n) * 0.003
    return F0 + 0.1 * np.sin(2 * np.pi * 1.9 * t) + 0.04 * np.sin(2 * np.pi * 5.7 * t + 1.0) + rough


def _broadband():
    u = F0 + 0.2 * mls(11)
    rig = _Rig(0.0, seed=1)
    return u, np.array([rig.step(c) for c in u]), F0


def _pair(**kw):
    bb = _broadband()
    return (
        pi.PreviewInverseCompensator(DT, 0.012, broadband=bb, compiled=True, **kw),
        pi.PreviewInverseCompensator(DT, 0.012, broadband=bb, compiled=False, **kw),
    )


def _state(comp) -> dict:
    out = {"buf": comp._buf.copy(), "ints": comp._ints.copy(), "raw": comp._raw.copy(), "w": comp._weights.copy()}
    t = comp._timing
    if t is not None:
        out.update(J=t._J.copy(), yh=t._yh.copy(), m=t._m.copy(), ti=t._ints.copy(), tf=t._floats.copy())
    return out


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if a[k].dtype.kind == "i":
            assert np.array_equal(a[k], b[k]), k
        else:
            np.testing.assert_allclose(a[k], b[k], rtol=RTOL, atol=0.0, equal_nan=True, err_msg=k)


def _drive(comp, rig, f, bad=()):
    """Call i: desired f[i+1], measured m_i, the true future as the preview (NaN at the calls in ``bad``)."""
    out, m = [], F0
    leads = comp.preview_leads
    for i in range(f.size - max(leads) - 1):
        pv = [f[i + 1 + k] for k in leads]
        meas = m
        if i in bad:
            pv[0] = math.nan
            meas = math.nan
        c = comp.command(f[i + 1], meas) if i % 97 == 5 else comp.command_ahead(f[i + 1], meas, pv)
        out.append(c)
        m = rig.step(c)
    return np.asarray(out)


@needs_numba
@pytest.mark.parametrize(
    "kw",
    [
        {},  # the default: one lead, the timing estimate on
        {"adapt_timing": False},
        {"lead_steps": 3, "refresh": True},  # every lead 1..3 written again at each exchange
    ],
)
def test_compiled_step_gives_the_numpy_paths_commands_and_state(kw):
    """On a rig 0.6 exchanges faster than the model: the timing correction moves (and the compiled path follows
    it), through plain ``command`` calls (no preview) and NaN previews and measurements."""
    a, b = _pair(**kw)
    f = _desired(1600)
    bad = {40, 41, 700, 1201}
    ca = _drive(a, _Rig(0.6), f, bad)
    cb = _drive(b, _Rig(0.6), f, bad)
    np.testing.assert_allclose(ca, cb, rtol=RTOL, atol=0.0)
    _same(_state(a), _state(b))
    assert a.estimates == pytest.approx(b.estimates, rel=RTOL, abs=0.0)
    if a._timing is not None:  # the correction ran, at a delay between samples
        assert a._timing.offset_steps < -0.3 and 0.0 < a._delay[0] < 1.0
    a.reset()  # and a reset starts both over the same way
    b.reset()
    _same(_state(a), _state(b))


@needs_numba
def test_timing_kernels_give_the_numpy_paths_estimate():
    """The estimator alone, open loop, with missing readings: the same estimate and correction at every step."""
    a = ta.TimingEstimator(_model(), F0, compiled=True)
    b = ta.TimingEstimator(_model(), F0, compiled=False)
    assert a.compiled and not b.compiled
    rig = _Rig(0.3, seed=5)
    for k, c in enumerate(_desired(1200, seed=4)):
        m = rig.step(c)
        for est in (a, b):
            est.sent(c)
            est.measured(math.nan if k % 151 == 7 else m)
        assert (a.n, a.offset_steps) == (b.n, pytest.approx(b.offset_steps, rel=RTOL, abs=0.0))
        assert a.estimate_steps == pytest.approx(b.estimate_steps, rel=RTOL, abs=0.0)
    assert a.offset_steps < -0.2  # it moved
    for name in ("_u", "_y", "_yh", "_m", "_J", "_ints"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=RTOL, atol=0.0, equal_nan=True)


def test_compiled_false_runs_the_numpy_path(monkeypatch):
    def refuse(*args):
        raise AssertionError("a compiled kernel ran with compiled=False")

    for mod, name in ((pi, "_step_kernel"), (ta, "_sent_kernel"), (ta, "_measured_kernel")):
        monkeypatch.setattr(mod, name, refuse)
    _, b = _pair()
    assert not b.compiled and not b._timing.compiled
    assert np.all(np.isfinite(_drive(b, _Rig(0.0), _desired(400))))


def test_compiled_must_be_true_or_false():
    with pytest.raises(ValueError, match="compiled"):
        pi.PreviewInverseCompensator(DT, 0.012, broadband=_broadband(), compiled="yes")
