import sys

from hawheel_core.cli import main

sys.exit(main())
