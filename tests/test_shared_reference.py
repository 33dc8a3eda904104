"""The reference is computed once per reference key and shared: the shared result equals the one computed alone
(bit for bit: the same deterministic computation), the key separates what the reference depends on, and the
table computes one reference per load case, serially or in worker processes with the same numbers."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rthm_mj.config import TestConfig
from rthm_mj.errors import ConfigError
from rthm_mj.loadcases import load_case
from rthm_mj.oracle import attach_diagnostics
from rthm_mj.shared_reference import (
    COMPENSATOR_FIELDS,
    TEST_ONLY_FIELDS,
    ReferenceStore,
    identification_key,
    reference_key,
)
from rthm_mj.table import compute_table, table_load_case
from rthm_mj.virtual_test import run_test

DUR = 20.0  # full-scale seconds: short runs, the sharing does not depend on the length


def test_key_ignores_only_test_fields_and_separates_the_rest():
    base = load_case(2, duration_full_s=DUR)
    same = base.replace(compensator="none", force_noise_N=0.01, transport_delay_s=0.03, tower="as-built", name="x")
    assert reference_key(same) == reference_key(base)
    for change in (
        {"seed": base.seed + 1},
        {"wind_mps": 12.0},
        {"reference_tower": "as-built"},
        {"duration_full_s": 30.0},
    ):
        assert reference_key(base.replace(**change)) != reference_key(base), change
    assert TEST_ONLY_FIELDS < {f.name for f in dataclasses.fields(TestConfig)}  # no stale names


@pytest.mark.parametrize("broadband", [False, True])
def test_shared_reference_gives_the_results_of_separate_runs(broadband):
    """Wind, reference and identification shared: every number as in separate runs (the identification does
    not depend on the compensator; a PRBS record taken for one is left out for those that do not take it)."""
    store = ReferenceStore(broadband=broadband)
    base = load_case(1, duration_full_s=DUR)
    for comp in ("none", "adaptive", "preview-inverse"):
        cfg = base.replace(compensator=comp)
        shared, alone = store.run_test(cfg), run_test(cfg)
        assert shared.metrics == alone.metrics
        assert shared.identification == alone.identification
        np.testing.assert_array_equal(shared.reference["RotThrust_[kN]"], alone.reference["RotThrust_[kN]"])
        for ch in ("FCmd_[N]", "FMeas_[N]", "TTDspFA_[m]"):
            np.testing.assert_array_equal(shared.test[ch], alone.test[ch])
    assert (store.computed, store.shared) == (1, 2)
    # narrowband first, then the PRBS record added once where preview-inverse first needs it
    assert store.identified == (1 if broadband else 2)
    key_fields = {f.name for f in dataclasses.fields(TestConfig)} - COMPENSATOR_FIELDS
    assert identification_key(base.replace(compensator="none")) == identification_key(base)
    for change in ({"seed": 2}, {"transport_delay_s": 0.03}, {"prbs_order": 10}):
        assert set(change) <= key_fields and identification_key(base.replace(**change)) != identification_key(base)


def _numbers(x):
    """A summary's numbers (not its compute times), arrays as lists: what must be bit for bit."""
    if isinstance(x, dict):
        return {k: _numbers(v) for k, v in x.items() if k not in ("wall_s", "timing")}
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x


def test_table_shares_one_reference_per_load_case_and_workers_agree():
    """One reference per load case; every number of the table, serial or on 2 workers (its tasks spread over
    them), is that of each compensator's test run alone (own wind, reference, identification; the oracle of the
    preview-inverse run attached as ``rthm run`` does)."""
    lc, rows, msgs, computed = table_load_case({"lc": 3, "duration": DUR, "out": None})
    assert lc == 3 and computed == 1 and list(rows) == ["none", "adaptive", "oracle", "preview-inverse"]
    assert sorted(msgs) == sorted(f"LC3 {c}: done in {rows[c]['wall_s']:.1f} s" for c in rows if c != "oracle")
    parallel = compute_table(DUR, [1, 3], workers=2)
    assert list(parallel) == [1, 3] and _numbers(parallel[3]) == _numbers(rows)
    for comp in ("none", "adaptive", "preview-inverse"):
        cfg = load_case(1, duration_full_s=DUR).replace(compensator=comp)
        alone = run_test(cfg)
        if comp == "preview-inverse":
            attach_diagnostics(alone, cfg)
            assert _numbers(parallel[1]["oracle"]) == _numbers(alone.metrics["oracle"] | {"status": "completed"})
        assert _numbers(parallel[1][comp]) == _numbers(alone.summary()), comp


def test_table_without_the_oracle_has_the_same_other_numbers(tmp_path):
    """``oracle=False`` (``rthm table --no-oracle``) leaves out the oracle row and its record, nothing else: every
    other number as with the oracle, serial or on 2 workers, and the runs written without an oracle record."""
    _, with_oracle, _, _ = table_load_case({"lc": 3, "duration": DUR, "out": None})
    _, serial, msgs, _ = table_load_case({"lc": 3, "duration": DUR, "out": None, "oracle": False})
    assert list(serial) == ["none", "adaptive", "preview-inverse"] and len(msgs) == 3
    want = _numbers(with_oracle)
    del want["oracle"], want["preview-inverse"]["oracle"]  # the bound, and the copy the run's metrics carry
    assert _numbers(serial) == want
    parallel = compute_table(DUR, [3], workers=2, oracle=False, out=tmp_path, write=_write_summary)
    assert _numbers(parallel[3]) == want
    written = json.loads((tmp_path / "LC3.json").read_text())
    assert [has_oracle for _, _, has_oracle in written.values()] == [False, False, False]


def test_bad_arguments():
    with pytest.raises(ConfigError, match="workers"):
        compute_table(DUR, [1], workers=0)
    with pytest.raises(ConfigError, match="oracle must be true or false"):
        compute_table(DUR, [1], oracle="no")
    with pytest.raises(ValueError, match="max_items"):
        ReferenceStore(0)


def test_sweep_computes_one_reference_per_key(tmp_path):
    from rthm_mj import shared_reference, sweep

    spec = sweep.SweepSpec(
        compensators=("none",),
        transport_delay_ms=(None, 30.0),
        seeds=(1, 2),
        base=TestConfig(duration_full_s=DUR, metrics_skip_full_s=5.0, identification_s=2.0),
    )
    store = shared_reference._PROCESS_STORE
    computed, shared = store.computed, store.shared
    rep = sweep.run_sweep(spec, tmp_path, workers=1, progress=False)
    assert rep.failed == 0 and rep.executed == 4
    assert store.computed - computed == 2 and store.shared - shared == 2  # one reference per seed
    assert shared_reference.group_by_reference([r.config(spec.base) for r in spec.runs()]) == [[0, 2], [1, 3]]


def _write_summary(lc, results, out):
    """A ``write`` for compute_table (top level: it runs in whichever process took the load case's last task)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = {c: [r.status, r.test.n, "oracle_record" in r.parts] for c, r in results.items()}
    (out / f"LC{lc}.json").write_text(json.dumps(rows))


def test_table_writes_each_load_case_once_its_runs_are_done(tmp_path):
    rows = compute_table(DUR, [1, 3], out=tmp_path, workers=2, write=_write_summary)
    for lc in (1, 3):
        written = json.loads((tmp_path / f"LC{lc}.json").read_text())
        assert list(written) == ["none", "adaptive", "preview-inverse"]
        for comp, (status, n, has_oracle) in written.items():
            assert status == rows[lc][comp]["status"] and n > 0 and has_oracle == (comp == "preview-inverse")
