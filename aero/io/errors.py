"""The error every reader in ``aero.io`` raises: it names the file, the line and the field."""

from __future__ import annotations


class InputFileError(ValueError):
    """A malformed, truncated or out-of-range turbine input file.

    A ``ValueError`` so that callers (and the ``rthm`` CLI) treat it as bad input. The message reads
    ``<file>, line <n>, field <name>: <what is wrong>``.
    """

    def __init__(self, path, line: int | None, field: str, message: str):
        self.path = str(path)
        self.line = line
        self.field = field
        where = f"{self.path}, line {line}" if line is not None else self.path
        super().__init__(f"{where}, field {field}: {message}")
