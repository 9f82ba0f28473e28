"""`uav-gcs`: ground tools."""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="uav-gcs", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("up", help="start simulator and autopilot (not built yet)")
    args = parser.parse_args(argv)
    print(f"uav-gcs: error: '{args.command}' is not built yet: the MAVLink processes come with "
          "issue #4; today `uav-sitl trim|modes|bench` work", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
