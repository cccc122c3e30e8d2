"""The trainers give the same weights and losses as the code the shipped checkpoints were trained with.

`PINNED` holds, per model, the per-epoch training and validation losses and a hash of the saved
weights of a 2-epoch training on fixed tiny synthetic demo sets (SLAP's pi_I, pi_R and the
monolithic ablation; PerAct). They were computed once on commit d4a3c2c, the last commit with
a separate training loop per trainer, by running this file as a script there
(``OMP_NUM_THREADS=1 PYTHONPATH=. python tests/test_training_reproducible.py``). Any change to
the order of random draws, batches, loss or augmentation operations, dtypes or optimiser calls
changes them. They are exact for this project's pinned torch on an x86-64 CPU; another torch
build or CPU may round differently, and then the values are recomputed from that commit.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from skills.baselines.peract import PerActConfig
from skills.baselines.peract_training import PerActTrainConfig, train_peract
from skills.baselines.voxel_grid import VoxelGridConfig
from skills.slap.inputs import SceneInputConfig
from skills.slap.interaction import InteractionConfig, SceneEncoderConfig
from skills.slap.monolithic import MonolithicConfig
from skills.slap.relative_action import RelativeActionConfig
from skills.slap.synthetic import synthetic_demo
from skills.slap.training import FitConfig, SlapTrainConfig, train_slap
from tests.slap_fakes import HashEmbedder

ENCODER = SceneEncoderConfig(width=16, latents=8, heads=2, self_attention_layers=1)


def _demos(points: int) -> list:
    return [synthetic_demo(s, points=points) for s in range(3)] + [
        synthetic_demo(s, "pour_into", "pour it into the bowl", points=points, keyframes=4) for s in range(3)]


def _slap_config() -> SlapTrainConfig:
    return SlapTrainConfig(
        models=("interaction", "relative_action", "monolithic"), seed=1, progress=False, val_fraction=0.34,
        face_aligned_spread=0.0,  # the synthetic fronts all face one way: align anyway, to train that path
        scene_cache_points=700, scene_inputs=SceneInputConfig(max_points=600, max_tokens=128),
        interaction=InteractionConfig(ENCODER, score_hidden=8),
        relative_action=RelativeActionConfig(sa1_hidden=(8, 8), sa2_hidden=(8, 16), global_hidden=(16, 16),
                                             decoder={"hidden": 16}),
        monolithic=MonolithicConfig(ENCODER, decoder={"hidden": 16}),
        interaction_fit=FitConfig(epochs=2, batch_size=3, lr=3e-3, reset_to_best=True),
        relative_fit=FitConfig(epochs=2, batch_size=3, samples_per_demo=2),
        monolithic_fit=FitConfig(epochs=2, batch_size=2, grad_clip=0.0))


def _peract_config() -> PerActTrainConfig:
    return PerActTrainConfig(
        seed=2, progress=False, val_fraction=0.34, scene_cache_points=700,
        voxels=VoxelGridConfig(grid_size=10, side=1.2, centre=(0.6, 0.0, 0.6), max_points=500),
        model=PerActConfig(grid_size=10, patch_size=5, stem_channels=4, width=16, latents=8, heads=2,
                           self_attention_layers=1, voxel_hidden=4, head_hidden=16, max_keyframes=4),
        fit=FitConfig(epochs=2, batch_size=2, lr=3e-3))


def _figures(history: list[dict], folder: Path) -> dict:
    weights = hashlib.sha256((folder / "model.safetensors").read_bytes()).hexdigest()[:16]
    return {"train": [h["train"]["loss"] for h in history], "val": [h["val"]["loss"] for h in history],
            "weights": weights}


def trained_figures(root: Path) -> dict[str, dict]:
    """model -> its per-epoch losses and the hash of its kept weights, for the fixed tiny runs."""
    import torch

    torch.set_num_threads(1)
    slap = train_slap(_demos(800), root / "slap", _slap_config(), embedder=HashEmbedder())
    figures = {name: _figures(r.history, root / "slap" / name) for name, r in slap.items()}
    peract = train_peract(_demos(600), root / "peract", _peract_config(), embedder=HashEmbedder())
    figures["peract"] = _figures(peract.history, root / "peract" / "peract")
    return figures


PINNED: dict[str, dict] = {
    "interaction": {
        "train": [11.399767875671387, 10.914282083511353],
        "val": [11.11997938156128, 10.999718189239502],
        "weights": "5954a8efbd6b7e85",
    },
    "relative_action": {
        "train": [0.028509336058050394, 0.02795804338529706],
        "val": [0.027753319591283798, 0.027069702744483948],
        "weights": "254df857feb417e3",
    },
    "monolithic": {
        "train": [1.046571210026741, 1.0278970077633858],
        "val": [0.8023054152727127, 0.7719337195158005],
        "weights": "730442727b884979",
    },
    "peract": {
        "train": [20.855498790740967, 20.56499147415161],
        "val": [20.2365779876709, 19.83742046356201],
        "weights": "3977ed6821517387",
    },
}


def test_trainers_reproduce_the_pinned_losses_and_weights(tmp_path):
    assert trained_figures(tmp_path) == PINNED


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        print(json.dumps(trained_figures(Path(tmp)), indent=4))
