"""``python -m skyfactor``: the same command line as the ``skyfactor`` console script."""

import sys

from .experiments.cli import main

sys.exit(main())
