"""``hawheel-workbench [SCENARIO]``: not built yet (issue 6)."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    print("hawheel-workbench: not built yet", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
