"""The rows of ``rthm table`` (``rthm_mj.table``): its compensators with their labels and the oracle's row. A module
of its own, importing nothing, so that the CLI can size and start the table's worker processes before it imports
the simulation (``rthm_mj.cli.table``)."""

from __future__ import annotations

#: (compensator, label) of the table's test rows, in its order: the paper's two, then the default compensator
STRATEGIES = (("none", "Test"), ("adaptive", "Test-Adaptive"), ("preview-inverse", "Test-PrevInv"))
ORACLE = ("oracle", "Oracle bound")
ORACLE_OF = "preview-inverse"  # the test whose rig, wind, seed and noise the oracle takes (and whose row it joins)
