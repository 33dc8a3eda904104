"""A hybrid test with the rig behind the lab link: identification and test over the link, the reference in-process.

The same pieces as a virtual test (``rthm_mj.virtual_test``): the wind, the rotor, the compensator, the loop, the
reference simulation and the metrics. Only the rig differs: a :class:`~rthm_mj.lab.client.LabRig`. As a lab does,
the identification (the delay test and the offline data of the adaptive start) runs over the link on the real
rig before the test; the reference simulation (ideal loading) is not a lab thing and runs here, after the test.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rthm_mj.hybrid import prime_pieces, run_loop
from rthm_mj.lab.client import LabRig, LinkStopped
from rthm_mj.result import CHANNELS, HybridTestResult, RunRecord
from rthm_mj.virtual_test import (
    SCALE,
    _limits,
    compute_metrics,
    identify,
    make_compensator,
    make_rotor,
    make_wind,
    n_exchanges,
    run_reference,
)


@dataclass
class LabTestResult(HybridTestResult):
    """A hybrid test over the lab link: a ``HybridTestResult`` plus the link's counts and timing report (``link``)
    and its per-exchange series of the test (``link_series``: ``LINK_CHANNELS``, one row per row of the test)."""

    link: dict = field(default_factory=dict)
    link_series: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {**super().summary(), "link": self.link}

    def _write_extra(self, out: Path) -> list[str]:
        """``link.tsv``: the link's series on the test's time base (listed in the folder's completion marker like
        the test's own files; a test stopped before its first exchange writes it with no rows)."""
        RunRecord({"Time_[s]": self.test["Time_[s]"], **self.link_series}).write_tsv(out / "link.tsv")
        return ["link.tsv"]


class _DesiredTap:
    """The compensator as it is, telling the rig the desired force too (it travels with each command)."""

    def __init__(self, comp, rig: LabRig):
        self._comp = comp
        self._rig = rig

    def command(self, desired_next, *args, **kwargs):
        self._rig.desired_N = float(desired_next)
        return self._comp.command(desired_next, *args, **kwargs)

    def command_ahead(self, desired_next, *args, **kwargs):  # a look-ahead compensator (preview-inverse)
        self._rig.desired_N = float(desired_next)
        return self._comp.command_ahead(desired_next, *args, **kwargs)

    def __getattr__(self, name):  # estimates, reset, ... of the compensator
        return getattr(self._comp, name)


def _empty_record(status: str, meta: dict) -> RunRecord:
    return RunRecord({k: np.empty(0) for k in CHANNELS}, meta, status)


def run_lab_test(cfg, rig: LabRig, *, sink=None, reference: RunRecord | None = None, wind=None) -> LabTestResult:
    """Identification and test on ``rig`` (paced on its exchange clock), then the reference in-process."""
    t0 = time.perf_counter()
    if abs(rig.dt_exchange - cfg.dt_exchange_s) > 1e-12:
        raise ValueError(f"the rig's dt_exchange {rig.dt_exchange} s differs from dt_exchange_s {cfg.dt_exchange_s}")
    wind = make_wind(cfg) if wind is None else wind
    rotor = make_rotor(cfg, wind)
    f0 = rotor.initial_thrust_N / SCALE.factor("force")
    meta = {
        "run": "test",
        "tower": cfg.tower,
        "compensator": cfg.compensator,
        "rig": f"lab link {rig.rig[0]}:{rig.rig[1]}",
    }
    ident = None
    try:
        rig.raise_on_halt = True  # the identification has no halt check of its own
        ident = identify(cfg, rig, f0)  # with the PRBS record where the compensator needs it
        rig.raise_on_halt = False
        comp = make_compensator(cfg, ident)
        # the compiled code loaded before the rig's clock starts at its reset, not in the first exchanges
        # (which it made overruns: 34 ms on LC2); a piece that fails here fails again in the loop's first
        # exchange, which records it as run_loop records any failure
        try:
            prime_pieces(rotor, comp, f0)
        except Exception:  # noqa: BLE001
            pass
        rig.reset(preload_N=f0)
        comp.reset()
        test = run_loop(
            rig,
            rotor,
            n_exchanges(cfg),
            scale=SCALE,
            compensator=_DesiredTap(comp, rig),
            run_name="test",
            sink=sink,
            meta=meta,
            initial_force_N=f0,
            limits=_limits(cfg),
            prime=False,
        )
    except LinkStopped as exc:
        test = _empty_record(f"stopped during the identification over the link: {exc}", meta)
    finally:
        rig.shutdown()  # ramp to zero and stop the rig, whatever ended the test
    link = rig.report()
    test.meta["link"] = link
    if test.n == 0:
        reference = _empty_record("not run: the test recorded nothing", {"run": "reference"})
    elif reference is None:
        reference = run_reference(cfg, wind, sink=sink)
    return LabTestResult(
        config=cfg.as_dict(),
        test=test,
        reference=reference,
        metrics=compute_metrics(test, reference, cfg),
        identification=ident.summary() if ident else {},
        wall_s=time.perf_counter() - t0,
        link=link,
        link_series=rig.segment_channels(test.n),
    )
