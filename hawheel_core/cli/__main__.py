"""``python -m hawheel_core.cli``: the ``hawheel`` command line."""

import sys

from hawheel_core.cli import main

sys.exit(main())
