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
