"""The oracle's command law on a doubled ring of its history (issue 12) gives, bit for bit, the commands of the
plain law: a shifted history of the last taps - lead desired forces and the look-ahead of the previous pass."""

from __future__ import annotations

import numpy as np
import pytest

from rthm_mj.oracle import ORACLE_LEAD, ORACLE_TAPS, _Oracle


def _plain_commands(g, lead, future, desired):
    """The law as written: history shifted by one each exchange, the look-ahead built sample by sample."""
    g_rev = np.asarray(g, dtype=float)[::-1].copy()
    n = g_rev.size
    hist = np.full(n - lead, desired[0])
    out = []
    for i, d in enumerate(desired):
        j = min(i, future.size - 1)
        ahead = [d + future[min(j + k, future.size - 1)] - future[j] for k in range(1, lead + 1)]
        hist[:-1] = hist[1:].copy()
        hist[-1] = d
        out.append(float(g_rev[: n - lead] @ hist + g_rev[n - lead :] @ ahead))
    return out


@pytest.mark.parametrize("n_future, n_run", [(3000, 3000), (200, 260)])  # a future shorter than the run: held
def test_ring_gives_the_plain_laws_commands_bit_for_bit(n_future, n_run):
    rng = np.random.default_rng(5)
    g = rng.standard_normal(ORACLE_TAPS) * np.exp(-np.arange(ORACLE_TAPS) / 900.0)
    future = 2.0 + 0.3 * rng.standard_normal(n_future)
    desired = 2.0 + 0.3 * rng.standard_normal(n_run)
    oracle = _Oracle(g, ORACLE_LEAD, future)
    ring = [oracle.command(float(d), 0.0) for d in desired]
    assert ring == _plain_commands(g, ORACLE_LEAD, future, desired)
