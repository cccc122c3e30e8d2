"""Argument helpers shared by sub-commands, with validation that names what is accepted."""

from __future__ import annotations

import argparse
import math
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from agent.errors import UsageError

SPLITS = ("seen", "unseen")


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative number, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite non-negative number, got {text}")
    return value


def positive_int(text: str) -> int:
    value = non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return value


def add_world_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=non_negative_int, default=0, help="apartment seed (default 0)")
    parser.add_argument("--split", choices=SPLITS, default="seen",
                        help="seen: training ranges and distractors; unseen: outside them (default seen)")


def make_world(seed: int, split: str):
    """Build a world, turning bad parameters into a UsageError (exit code 2)."""
    from worlds import make

    try:
        return make(seed=seed, split=split)
    except ValueError as err:
        raise UsageError(str(err)) from err


def write_atomically(out: Path, write: Callable[[Path], None]) -> None:
    """Fill a temporary sibling folder, then move it into place: no half-written output on failure."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} exists and is not a folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        write(tmp)
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def seed_block_range(text: str) -> range:
    """argparse type for ``--seeds A:B``."""
    from agent.seeds import parse_seed_range

    try:
        return parse_seed_range(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def add_seed_args(parser: argparse.ArgumentParser, seed: int, episodes: int, per: str = "") -> None:
    """``--seeds A:B``, with ``--seed`` and ``--episodes`` as its shorthand (seed, seed + episodes)."""
    from agent.seeds import blocks_text

    per = f" {per}" if per else ""
    parser.add_argument("--seeds", type=seed_block_range, default=None, metavar="A:B",
                        help=f"seeds A to B-1{per}, e.g. 10000:10100 for the test block (blocks: {blocks_text()})")
    parser.add_argument("--seed", type=non_negative_int, default=None,
                        help=f"first seed (default {seed}); with --episodes, shorthand for --seeds")
    parser.add_argument("--episodes", type=positive_int, default=None,
                        help=f"number of seeds{per} (default {episodes})")
    parser.set_defaults(seed_defaults=(seed, episodes))


def seeds_of(args: argparse.Namespace) -> range:
    """The seeds an evaluation runs: ``--seeds``, else ``--seed`` and ``--episodes``."""
    if args.seeds is not None:
        if args.seed is not None or args.episodes is not None:
            raise UsageError("give either --seeds A:B or --seed/--episodes, not both")
        return args.seeds
    seed, episodes = args.seed_defaults
    seed = seed if args.seed is None else args.seed
    return range(seed, seed + (episodes if args.episodes is None else args.episodes))


def add_fanout_args(parser: argparse.ArgumentParser, records: bool = True) -> None:
    """``--workers``, ``--ray-address`` and (for evaluations) ``--records`` and ``--resume``."""
    parser.add_argument("--workers", type=positive_int, default=None,
                        help="worker processes on a local Ray (default 1: in this process, no Ray; with "
                             "--ray-address: one per CPU of the cluster)")
    parser.add_argument("--ray-address", default=None, metavar="ADDRESS",
                        help="join a Ray cluster started with `ray start --head` (e.g. 10.0.0.5:6379)")
    if records:
        parser.add_argument("--records", type=Path, default=None,
                            help="stream each episode's record to this JSONL file as it finishes")
        parser.add_argument("--resume", action="store_true",
                            help="skip the episodes --records already holds (the same configuration only)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def fanout_config(args: argparse.Namespace):
    from agent.fanout import FanoutConfig

    records = getattr(args, "records", None)
    resume = getattr(args, "resume", False)
    if resume and records is None:
        raise UsageError("--resume needs --records FILE to resume from")
    return FanoutConfig(workers=args.workers, ray_address=args.ray_address, records=records, resume=resume,
                        progress=not args.quiet)


def write_json(path: Path, data) -> None:
    """Write ``data`` as JSON through a temporary sibling, so no half-written file is left."""
    import json

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2))
    tmp.replace(path)
