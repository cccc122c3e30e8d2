"""``train_summary.json``: a training run's config and results, rewritten as the run goes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

SUMMARY = "train_summary.json"


def _plain(value: object) -> object:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def write_train_summary(folder: str | Path, config: object, **records: object) -> Path:
    """Write ``folder/train_summary.json`` = ``{"config": config, **records}`` (dataclasses as dicts).

    The file is written under a temporary name and renamed, so a run interrupted while writing
    keeps its previous summary whole.
    """
    folder = Path(folder)
    summary = {"config": dataclasses.asdict(config), **{k: _plain(v) for k, v in records.items()}}
    tmp = folder / f".{SUMMARY}.tmp"
    tmp.write_text(json.dumps(summary, indent=2, default=str))
    tmp.replace(folder / SUMMARY)
    return folder / SUMMARY
