"""``python -m bsc_qp``: the ``bsc-qp`` command line."""

import sys

from .cli import main

sys.exit(main())
