"""``python -m smc_mj.cli``: the ``smc-mj`` command."""

import sys

from smc_mj.cli import main

sys.exit(main())
