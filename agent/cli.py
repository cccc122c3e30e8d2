"""`agent` console script: one sub-command group per capability.

Each group lives in its own module under ``agent.commands`` and exposes
``register(subparsers)``; this file only wires them together and maps bad
input (``UsageError``) to exit code 2 with a clear message.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from agent.commands import bench, dataset, demos, evaluate, planner, run, train, world
from agent.errors import UsageError

COMMAND_GROUPS = (run, world, bench, dataset, planner, evaluate, train, demos)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="agent",
        description="Language-driven mobile manipulation on a simulated Stretch 3 (SLAP reproduction).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except UsageError as err:
        print(f"agent: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("agent: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
