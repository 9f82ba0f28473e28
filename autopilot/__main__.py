"""`uav-autopilot`: the autopilot process."""
from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    print("uav-autopilot: error: the autopilot process is not built yet (issues #3 and #4)", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
