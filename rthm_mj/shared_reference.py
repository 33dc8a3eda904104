"""The reference simulation computed once and shared by every test it judges.

The reference (ideal loading system on the reference tower, same wind and rotor) does not depend on the test's
compensator, loading hardware, sensor noise or identification, so a table or a sweep that runs several tests on
the same wind needs it once. ``reference_key`` says which configurations share one: every ``TestConfig`` field
except ``TEST_ONLY_FIELDS`` (a field added later is in the key, so at worst a reference is computed twice, never
shared where it should not be). ``ReferenceStore`` keeps the last few (wind, reference) pairs of a process.
"""

from __future__ import annotations

import dataclasses
import json
from collections import OrderedDict
from collections.abc import Mapping

from rthm_mj.compensation.registry import NEEDS_BROADBAND
from rthm_mj.config import TestConfig
from rthm_mj.identify import Identification
from rthm_mj.result import HybridTestResult, RunRecord
from rthm_mj.setup_phase import check_compensator
from rthm_mj.virtual_test import identify_test_rig, make_wind, run_reference, run_test

#: Fields that change the test only (the reference reads none of them: ``virtual_test.run_reference``).
TEST_ONLY_FIELDS = frozenset(
    {
        "name",
        "compensator",
        "compensator_params",
        "transport_delay_s",
        "force_lag_s",
        "force_noise_N",
        "disp_noise_m",
        "tower",
        "identification_s",
        "metrics_skip_full_s",
    }
)


def reference_key(cfg: TestConfig | Mapping) -> str:
    """What the reference of ``cfg`` (a TestConfig or its ``as_dict()``) depends on, as a canonical string
    (equal strings: the same reference)."""
    items = cfg.as_dict() if isinstance(cfg, TestConfig) else dict(cfg)
    d = {k: v for k, v in items.items() if k not in TEST_ONLY_FIELDS}
    return json.dumps(d, sort_keys=True, default=str)


#: Fields that change the test but not its identification (``virtual_test.run_test`` identifies the test rig
#: before building the compensator): tests that differ only in these share one identification.
COMPENSATOR_FIELDS = frozenset({"name", "compensator", "compensator_params"})


def identification_key(cfg: TestConfig) -> str:
    """What the identification on the test rig of ``cfg`` depends on (every field but ``COMPENSATOR_FIELDS``)."""
    d = {k: v for k, v in cfg.as_dict().items() if k not in COMPENSATOR_FIELDS}
    return json.dumps(d, sort_keys=True, default=str)


def narrowband(ident: Identification) -> Identification:
    """``ident`` without its PRBS record: what a compensator that does not take it gets from ``run_test``."""
    if ident.prbs_command is None:
        return ident
    return dataclasses.replace(ident, prbs_command=None, prbs_measured=None)


def group_by_reference(configs) -> list[list[int]]:
    """Indices of ``configs`` grouped by reference key, groups and members in order of first appearance."""
    groups: dict[str, list[int]] = {}
    for i, cfg in enumerate(configs):
        groups.setdefault(reference_key(cfg), []).append(i)
    return list(groups.values())


class ReferenceStore:
    """(wind, reference record) by ``reference_key``, the ``max_items`` most recently used kept; and the
    identification of the test rig by ``identification_key`` (the last ``max_items``), shared by tests that
    differ only in their compensator. ``broadband``: identify with the PRBS record from the start (a table whose
    compensators include one that needs it), else it is added when a test first needs it."""

    def __init__(self, max_items: int = 4, *, broadband: bool = False):
        if not (isinstance(max_items, int) and max_items >= 1):
            raise ValueError(f"max_items must be an integer >= 1, got {max_items!r}")
        self.max_items = max_items
        self.broadband = bool(broadband)
        self._items: OrderedDict[str, tuple[object, RunRecord]] = OrderedDict()
        self._idents: OrderedDict[str, Identification] = OrderedDict()
        self.computed = 0  # references simulated
        self.shared = 0  # requests answered from the store
        self.identified = 0  # identifications made

    def get(self, cfg: TestConfig) -> tuple[object, RunRecord]:
        """The wind field and the reference record of ``cfg`` (simulated on first request)."""
        key = reference_key(cfg)
        if key in self._items:
            self._items.move_to_end(key)
            self.shared += 1
            return self._items[key]
        wind = make_wind(cfg)
        item = (wind, run_reference(cfg, wind))
        self.computed += 1
        self._items[key] = item
        while len(self._items) > self.max_items:
            self._items.popitem(last=False)
        return item

    def identification(self, cfg: TestConfig, wind) -> Identification:
        """The identification ``run_test`` would make for ``cfg`` (with the PRBS record where its compensator
        takes one), made once per ``identification_key``."""
        key = identification_key(cfg)
        wide = cfg.compensator in NEEDS_BROADBAND
        ident = self._idents.get(key)
        if ident is None or (wide and ident.prbs_command is None):
            # the sine and multisine records start from the same reset: identical with or without the PRBS
            ident = identify_test_rig(cfg, wind, broadband=wide or self.broadband)
            self.identified += 1
            self._idents[key] = ident
        self._idents.move_to_end(key)
        while len(self._idents) > self.max_items:
            self._idents.popitem(last=False)
        return ident if wide else narrowband(ident)

    def run_test(self, cfg: TestConfig) -> HybridTestResult:
        """``virtual_test.run_test`` with the shared wind, reference and identification."""
        check_compensator(cfg)  # bad input before anything is computed, as run_test itself
        wind, reference = self.get(cfg)
        return run_test(cfg, reference=reference, wind=wind, identification=self.identification(cfg, wind))


_PROCESS_STORE = ReferenceStore(max_items=2)  # a wind field of a 380 s case is ~30 MB


def run_test_shared(cfg: TestConfig) -> HybridTestResult:
    """``run_test`` with this process's store: tests of one reference key run one after another in a process
    (a sweep worker) simulate it once. A top-level function, so it pickles by reference into workers."""
    return _PROCESS_STORE.run_test(cfg)
