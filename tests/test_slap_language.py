"""Instruction embeddings: MiniLM's sentence vector followed by its token vectors (loads the model: slow)."""

import numpy as np
import pytest

from skills.slap.language import EMBEDDING_DIM, MiniLMEmbedder, embed_all


@pytest.mark.slow
def test_minilm_embedding_is_sentence_then_tokens_and_cached():
    embedder = MiniLMEmbedder()
    a = embedder.embed("Open the top drawer")
    assert a.ndim == 2 and a.shape[1] == EMBEDDING_DIM and a.shape[0] >= 1 + 4  # [CLS] open the top drawer [SEP]
    assert np.linalg.norm(a[0]) == pytest.approx(1.0, abs=1e-5)
    assert embedder.embed("open the top drawer  ") is a  # normalized key, computed once
    b = embed_all(embedder, ["open the top drawer", "pour into the bowl", "open the top drawer"])
    assert set(b) == {"open the top drawer", "pour into the bowl"}
    assert float(b["open the top drawer"][0] @ b["pour into the bowl"][0]) < 0.9
