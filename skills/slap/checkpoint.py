"""SLAP checkpoints: a folder with ``model.safetensors`` (weights) and ``config.json``.

The JSON names the model kind, its config and the input config it was trained with (so run time
prepares clouds exactly as training did), and free-form metadata (skills and their keyframe
counts, the text embedder's name, validation losses). safetensors holds tensors only and cannot
run code on load, unlike pickled torch files. Files are written to temporary names and renamed,
so an interrupted save keeps the previous checkpoint whole.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

from safetensors.torch import load_file, save_file
from torch import nn

from skills.slap.inputs import CropInputConfig, SceneInputConfig
from skills.slap.interaction import InteractionConfig, InteractionPredictor
from skills.slap.monolithic import MonolithicConfig, MonolithicPolicy
from skills.slap.relative_action import RelativeActionConfig, RelativeActionPredictor

FORMAT_VERSION = 1
WEIGHTS = "model.safetensors"
CONFIG = "config.json"

# kind -> (model config class, model class, input config class)
KINDS: dict[str, tuple[type, type, type]] = {
    "interaction": (InteractionConfig, InteractionPredictor, SceneInputConfig),
    "relative_action": (RelativeActionConfig, RelativeActionPredictor, CropInputConfig),
    "monolithic": (MonolithicConfig, MonolithicPolicy, SceneInputConfig),
}


def kind_of(model: nn.Module) -> str:
    for kind, (_, model_cls, _) in KINDS.items():
        if isinstance(model, model_cls):
            return kind
    raise TypeError(f"not a SLAP model: {type(model).__name__}; known: {', '.join(KINDS)}")


@dataclass
class Checkpoint:
    """A loaded checkpoint: the model (in eval mode), its input config and metadata."""

    kind: str
    model: nn.Module
    inputs: SceneInputConfig | CropInputConfig
    meta: dict


def save_checkpoint(folder: str | Path, model: nn.Module, inputs: SceneInputConfig | CropInputConfig,
                    meta: dict | None = None) -> Path:
    kind = kind_of(model)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    record = {"format_version": FORMAT_VERSION, "kind": kind, "model": dataclasses.asdict(model.config),
              "inputs": dataclasses.asdict(inputs), "meta": meta or {}}
    state = {k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    tmp_w, tmp_c = folder / f".{WEIGHTS}.tmp", folder / f".{CONFIG}.tmp"
    save_file(state, str(tmp_w), metadata={"kind": kind})
    tmp_c.write_text(json.dumps(record, indent=2, sort_keys=True))
    os.replace(tmp_w, folder / WEIGHTS)
    os.replace(tmp_c, folder / CONFIG)
    return folder


def load_checkpoint(folder: str | Path, expect: str | None = None) -> Checkpoint:
    """The model in ``folder`` (eval mode); ``expect`` checks its kind."""
    folder = Path(folder)
    if not (folder / CONFIG).is_file() or not (folder / WEIGHTS).is_file():
        raise FileNotFoundError(f"{folder} is not a SLAP checkpoint (needs {CONFIG} and {WEIGHTS})")
    record = json.loads((folder / CONFIG).read_text())
    if record.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{folder} has checkpoint format {record.get('format_version')}; this code reads "
                         f"{FORMAT_VERSION}")
    kind = record["kind"]
    if kind not in KINDS:
        raise ValueError(f"{folder} holds an unknown model kind {kind!r}; known: {', '.join(KINDS)}")
    if expect is not None and kind != expect:
        raise ValueError(f"{folder} holds a {kind!r} model, expected {expect!r}")
    config_cls, model_cls, inputs_cls = KINDS[kind]
    model = model_cls(config_cls(**record["model"]))
    model.load_state_dict(load_file(str(folder / WEIGHTS)), strict=True)
    model.eval()
    return Checkpoint(kind, model, inputs_cls(**record["inputs"]), record.get("meta", {}))
