"""Where the planner keeps what it derives once: a converted model, the dataset, embedding indexes.

Why a cache and not the repository: these files are large (a 540 MB fp32 model, a
225 MB dataset) and fully reproducible from installed packages, so they are
rebuilt on first use instead of being shipped. Everything lands under one
folder, ``$SLAP_STRETCH_CACHE`` or ``~/.cache/slap-stretch``; deleting it is
always safe.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from planner.dataset import SPLITS, DatasetConfig, read_split, write_dataset

CACHE_ENV = "SLAP_STRETCH_CACHE"

Log = Callable[[str], None]


def log_to_stderr(message: str) -> None:
    """The default progress channel: one line on stderr, so stdout stays clean for tables."""
    print(message, file=sys.stderr, flush=True)


def cache_dir(override: Path | str | None = None) -> Path:
    """The cache root: ``override``, else ``$SLAP_STRETCH_CACHE``, else ``~/.cache/slap-stretch``."""
    if override is not None:
        return Path(override).expanduser()
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "slap-stretch"


@dataclass(frozen=True)
class CaseRecord:
    """One dataset line as the planner uses it."""

    instruction: str
    plan: tuple[str, ...]
    family: int | None = None
    template: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.instruction, str) or not self.instruction.strip():
            raise ValueError("a case needs a non-empty instruction")
        if not self.plan:
            raise ValueError(f"the case {self.instruction!r} has an empty plan")


def dataset_dir(seed: int = 0, root: Path | str | None = None, log: Log = log_to_stderr) -> Path:
    """The default dataset for ``seed`` (all splits), generated into the cache on first use (~15 s).

    The planner always draws its examples and training data from the *full*
    default dataset, never from a ``--limit`` run: a smaller run samples other
    instructions, and some of them are test or unseen instructions of the full one.
    """
    out = cache_dir(root) / "datasets" / f"seed-{seed}"
    if all((out / f"{split}.jsonl").is_file() for split in SPLITS):
        return out
    log(f"planner: generating the task-planning dataset (seed {seed}) into {out} (once, ~15 s)")
    write_dataset(out, DatasetConfig(seed=seed), overwrite=True, progress=False)
    return out


def read_cases(path: Path | str) -> Iterator[CaseRecord]:
    """Read a dataset split or any case file in the docs/SKILLS.md format."""
    for row in read_split(path):
        family = row.get("family")
        yield CaseRecord(
            instruction=str(row["instruction"]),
            plan=tuple(row["plan"]),
            family=int(family) if family is not None else None,
            template=row.get("template"),
        )


def split_cases(
    split: str, seed: int = 0, root: Path | str | None = None, log: Log = log_to_stderr
) -> list[CaseRecord]:
    """All cases of one split of the default dataset."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; accepted: {', '.join(SPLITS)}")
    return list(read_cases(dataset_dir(seed, root, log) / f"{split}.jsonl"))
