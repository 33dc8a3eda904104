"""Rows of a 2-D float array as delimited text, byte for byte what ``np.savetxt(fh, data, fmt=fmt,
delimiter=delimiter)`` writes, about 3x faster: ``np.savetxt`` formats row by row in Python (a numpy scalar
tuple per row); here a block of rows is formatted by one ``%`` of a repeated row format over Python floats
(``%`` formats a float and a numpy float64 the same way, nan and inf included). The time series of every
``rthm run --out`` (``RunRecord.write_tsv``, ``openfast_io.write_out``) are written this way."""

from __future__ import annotations

import numpy as np

#: rows formatted per ``%`` (bounds the size of the temporary string: ~2 MB for 25 channels)
BLOCK_ROWS = 4096


def write_rows(fh, data, fmt: str, delimiter: str = "\t") -> None:
    """Write the rows of the 2-D array ``data`` to the text file ``fh``, each value formatted by ``fmt``, values
    separated by ``delimiter``, each row ended by a newline (as ``np.savetxt``)."""
    data = np.asarray(data, dtype=float)
    if data.ndim != 2:
        raise ValueError(f"write_rows needs a 2-D array, got {data.ndim}-D")
    row = delimiter.join([fmt] * data.shape[1]) + "\n"
    for i in range(0, data.shape[0], BLOCK_ROWS):
        block = data[i : i + BLOCK_ROWS]
        fh.write((row * block.shape[0]) % tuple(block.ravel().tolist()))
