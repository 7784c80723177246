"""``python -m ptlum``: the ``ptlum`` command line."""

import sys

from ptlum.experiments.cli import main

sys.exit(main())
