"""Test doubles for SLAP: a deterministic stand-in for MiniLM (loading it takes seconds)."""

import hashlib

import numpy as np


class HashEmbedder:
    """(1 + words, 384) vectors seeded by each word's hash: same text, same array; different texts differ."""

    name = "test-hash"

    def embed(self, text: str) -> np.ndarray:
        words = text.strip().lower().split() or [""]
        rows = [np.random.default_rng(int(hashlib.sha256(w.encode()).hexdigest()[:8], 16)).normal(size=384)
                for w in words]
        rows = [np.mean(rows, axis=0), *rows]
        return np.stack([r / np.linalg.norm(r) for r in rows]).astype(np.float32)


def train_tiny_open_fridge(root):
    """A tiny SLAP model trained for one epoch on four synthetic "open_fridge" demos, for tests that
    need a real checkpoint but not a good one: (run folder, the demos)."""
    from skills.slap.demos import DemoFile, load_demos
    from skills.slap.inputs import SceneInputConfig
    from skills.slap.interaction import InteractionConfig, SceneEncoderConfig
    from skills.slap.relative_action import RelativeActionConfig
    from skills.slap.synthetic import synthetic_demo
    from skills.slap.training import FitConfig, SlapTrainConfig, train_slap

    with DemoFile(root / "demos.h5", "a") as f:
        for seed in range(4):
            f.write(f"open_fridge/seed_{seed:05d}", synthetic_demo(seed, "open_fridge", "open the fridge", points=1500))
    config = SlapTrainConfig(
        models=("interaction", "relative_action"), seed=0, progress=False, val_fraction=0.25,
        scene_inputs=SceneInputConfig(max_points=1500, max_tokens=256),
        interaction=InteractionConfig(SceneEncoderConfig(width=32, latents=16, heads=2, self_attention_layers=1),
                                      score_hidden=16),
        relative_action=RelativeActionConfig(sa1_hidden=(16, 16), sa2_hidden=(16, 32), global_hidden=(32, 32),
                                             decoder={"hidden": 32}),
        interaction_fit=FitConfig(epochs=1, batch_size=2), relative_fit=FitConfig(epochs=1, batch_size=2))
    demos = load_demos(root / "demos.h5")
    train_slap(demos, root / "run", config, embedder=HashEmbedder())
    return root / "run", demos
