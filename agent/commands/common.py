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
