"""``python -m rthm_mj.cli``: the ``rthm`` command where its script is not on PATH."""

import sys

from rthm_mj.cli import main

sys.exit(main())
