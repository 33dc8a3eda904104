"""``rthm_mj.text_rows.write_rows`` writes byte for byte what ``np.savetxt`` writes (the time series files of every
run: TSV with %.9g, OpenFAST .out with %.9E), on awkward values and across its block boundary."""

from __future__ import annotations

import io

import numpy as np
import pytest

from rthm_mj import text_rows
from rthm_mj.text_rows import write_rows


def _awkward(n: int, m: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    data = rng.standard_normal((n, m)) * 10.0 ** rng.integers(-12, 12, (n, m))
    specials = [np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-310, 5e-324, 1.7976931348623157e308, 123456789.5, 0.1]
    data.flat[: len(specials)] = specials
    return data


@pytest.mark.parametrize("fmt", ["%.9g", "%.9E"])
def test_same_bytes_as_savetxt(fmt, monkeypatch):
    monkeypatch.setattr(text_rows, "BLOCK_ROWS", 7)  # several blocks and a short last one
    for shape in ((50, 5), (1, 3), (0, 4), (13, 1)):
        data = _awkward(*shape)
        ours, numpy = io.StringIO(), io.StringIO()
        write_rows(ours, data, fmt)
        np.savetxt(numpy, data, delimiter="\t", fmt=fmt)
        assert ours.getvalue() == numpy.getvalue(), (fmt, shape)


def test_refuses_a_1d_array():
    with pytest.raises(ValueError, match="2-D"):
        write_rows(io.StringIO(), np.zeros(3), "%.9g")
