"""``agent dataset generate``: write the task-planning dataset (planner.dataset) to a directory.

Bad input (a non-empty output directory, a zero limit) raises UsageError, which
the CLI reports with exit code 2.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from agent.errors import UsageError
from planner.dataset import SPLITS, DatasetConfig, write_dataset


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``dataset`` command group to the top-level parser."""
    group = subparsers.add_parser("dataset", help="task-planning dataset (instructions -> skill code)")
    commands = group.add_subparsers(dest="dataset_command", metavar="COMMAND", required=True)
    gen = commands.add_parser(
        "generate",
        help="generate the 16-family dataset as JSONL splits",
        description=(
            f"Write {', '.join(f'{s}.jsonl' for s in SPLITS)} and stats.json to --out. "
            "Deterministic for a seed; the directory appears only once complete."
        ),
    )
    gen.add_argument("--out", type=Path, required=True, help="output directory (must be new or empty)")
    gen.add_argument("--seed", type=int, default=0, help="random seed (non-negative; default 0)")
    gen.add_argument(
        "--limit",
        type=int,
        default=None,
        help="at most N train+test samples per family (quick runs); unseen splits shrink with it",
    )
    gen.add_argument("--overwrite", action="store_true", help="replace a non-empty --out directory")
    gen.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    gen.set_defaults(handler=_generate)


def _generate(args: argparse.Namespace) -> int:
    try:
        config = DatasetConfig(seed=args.seed, limit=args.limit)
    except ValueError as err:
        raise UsageError(str(err)) from None
    start = time.perf_counter()
    try:
        stats = write_dataset(args.out, config, overwrite=args.overwrite, progress=not args.quiet)
    except FileExistsError as err:
        raise UsageError(f"--out: {err}; accepted: a new or empty directory, or add --overwrite") from None
    elapsed = time.perf_counter() - start
    if not args.quiet:
        print(stats.table())
    print(f"wrote {stats.total} samples to {args.out} in {elapsed:.1f} s (seed {config.seed})")
    return 0
