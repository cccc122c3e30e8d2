"""Seed blocks: which episodes are for development and which are the test that figures report.

An episode's seed is the seed of its apartment (``worlds.make(seed, split)``) in every
evaluation, so a seed names the same apartment in `agent eval skill`, `agent eval slap`,
`agent eval e2e`, `agent demos collect` and `agent run`.

- **dev**: the seen split, seeds 0-999, for demonstrations and training; the unseen split,
  seeds 100-999, for finding and fixing failures: trace, plot and step through them freely.
- **test**: the unseen split, seeds 10000 and up. Run by the evaluations and counted, never
  traced: no test episode is opened to see why it failed, no constant is chosen because of
  one. The figures README.md and BENCHMARKS.md report as results are test-block figures.

Seeds outside both blocks (unseen 0-99 and 1000-9999, seen 1000 and up) may be used for
anything, and figures on them are labelled "outside the blocks".
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

DEV = "dev"
TEST = "test"
OUTSIDE = "outside the blocks"
MIXED = "mixed"


@dataclass(frozen=True)
class SeedBlock:
    """A named range of seeds on one split: ``start`` <= seed < ``stop`` (None: no end)."""

    name: str
    split: str
    start: int
    stop: int | None
    purpose: str

    def __contains__(self, seed: int) -> bool:
        return seed >= self.start and (self.stop is None or seed < self.stop)

    def describe(self) -> str:
        end = "and up" if self.stop is None else f"to {self.stop - 1}"
        return f"{self.name}: {self.split} {self.start} {end} ({self.purpose})"


BLOCKS = (
    SeedBlock(DEV, "seen", 0, 1000, "demonstrations and training"),
    SeedBlock(DEV, "unseen", 100, 1000, "finding and fixing failures: trace freely"),
    SeedBlock(TEST, "unseen", 10000, None, "reported results: run and counted, never traced"),
)
TEST_BLOCK = BLOCKS[2]


def block_of(split: str, seed: int) -> str:
    """"dev", "test" or "outside the blocks" for one seed on ``split``."""
    for block in BLOCKS:
        if block.split == split and seed in block:
            return block.name
    return OUTSIDE


def block_label(split: str, seeds: Iterable[int]) -> str:
    """The block every seed lies in, or "mixed" when they span several."""
    names = {block_of(split, s) for s in seeds}
    if not names:
        return OUTSIDE
    return names.pop() if len(names) == 1 else MIXED


def in_test_block(split: str, seed: int) -> bool:
    return block_of(split, seed) == TEST


def parse_seed_range(text: str) -> range:
    """"A:B" -> seeds A, A+1, ..., B-1 (Python's half-open range); B > A >= 0."""
    first, sep, last = text.partition(":")
    try:
        if not sep:
            raise ValueError
        start, stop = int(first), int(last)
    except ValueError:
        raise ValueError(f"expected seeds as A:B (A included, B not, e.g. 10000:10100), got {text!r}") from None
    if start < 0 or stop <= start:
        raise ValueError(f"expected seeds A:B with 0 <= A < B, got {text!r}")
    return range(start, stop)


def seed_range(seeds: str | None, seed: int, episodes: int) -> range:
    """The seeds of an evaluation: ``--seeds A:B`` when given, else ``--seed`` and ``--episodes``."""
    return parse_seed_range(seeds) if seeds is not None else range(seed, seed + episodes)


def blocks_text() -> str:
    """The blocks, one a line, for help texts and refusals."""
    return "; ".join(block.describe() for block in BLOCKS)
