"""SLAP's modified set abstraction against a brute-force numpy reference."""

import numpy as np
import pytest
import torch

from skills.slap.set_abstraction import SetAbstraction, SetAbstractionConfig, ball_query


def reference_neighbours(source: np.ndarray, centres: np.ndarray, radius: float, k: int) -> list[list[int]]:
    out = []
    for c in centres:
        d = np.linalg.norm(source - c, axis=1)
        inside = np.nonzero(d <= radius)[0]
        out.append(sorted(inside[np.argsort(d[inside], kind="stable")][:k].tolist()))
    return out


def reference_layer(layer: SetAbstraction, source, feats, centres) -> np.ndarray:
    """Concatenate [features, (x_j - c_i) / r] per neighbour, run the MLP, max-pool: the textbook way."""
    cfg = layer.config
    linears = [layer.first] + [m for m in layer.rest if isinstance(m, torch.nn.Linear)]
    out = np.zeros((len(centres), cfg.out_features))
    for i, nbrs in enumerate(reference_neighbours(source, centres, cfg.radius, cfg.max_neighbours)):
        if not nbrs:
            continue
        h = np.concatenate([feats[nbrs], (source[nbrs] - centres[i]) / cfg.radius], axis=1)
        for j, lin in enumerate(linears):
            h = h @ lin.weight.detach().numpy().T.astype(np.float64) + lin.bias.detach().numpy()
            if j < len(linears) - 1:
                h = np.maximum(h, 0)
        out[i] = h.max(axis=0)
    return out


@pytest.fixture
def cloud():
    rng = np.random.default_rng(0)
    source = rng.uniform(0, 0.5, size=(600, 3)).astype(np.float32)
    centres = np.concatenate([rng.uniform(0, 0.5, size=(40, 3)), [[5.0, 5.0, 5.0]]]).astype(np.float32)
    feats = rng.uniform(size=(600, 4)).astype(np.float32)
    return source, centres, feats


@pytest.mark.parametrize("search", ["kdtree", "torch"])
def test_ball_query_finds_the_nearest_k_within_the_radius(cloud, search):
    source, centres, _ = cloud
    index, valid = ball_query(torch.from_numpy(source), torch.from_numpy(centres), 0.08, 6, search)
    assert index.shape == valid.shape == (41, 6)
    expected = reference_neighbours(source, centres, 0.08, 6)
    got = [sorted(index[i][valid[i]].tolist()) for i in range(len(centres))]
    assert got == expected
    assert not valid[-1].any()  # the far-away centre has no neighbours
    assert any(len(e) < 6 for e in expected) and any(len(e) == 6 for e in expected)  # both cases exercised


@pytest.mark.parametrize("search", ["kdtree", "torch"])
def test_layer_matches_the_concatenate_then_mlp_reference(cloud, search):
    source, centres, feats = cloud
    torch.manual_seed(0)
    layer = SetAbstraction(SetAbstractionConfig(4, 0.08, 6, (16, 24, 8), search))
    with torch.no_grad():
        out = layer(torch.from_numpy(source), torch.from_numpy(feats), torch.from_numpy(centres)).numpy()
    assert out.shape == (41, 8)
    np.testing.assert_allclose(out, reference_layer(layer, source, feats, centres), atol=1e-4)
    np.testing.assert_array_equal(out[-1], 0.0)  # empty neighbourhood -> zeros, not -inf


def test_layer_is_differentiable_and_bad_feature_width_is_refused(cloud):
    source, centres, feats = cloud
    for hidden in ((16,), (16, 8, 8)):
        layer = SetAbstraction(SetAbstractionConfig(4, 0.08, 6, hidden))
        out = layer(torch.from_numpy(source), torch.from_numpy(feats).requires_grad_(), torch.from_numpy(centres))
        out.sum().backward()
        assert layer.first.weight.grad is not None and layer.first.weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="source_features must be"):
        layer(torch.from_numpy(source), torch.from_numpy(feats[:, :3]), torch.from_numpy(centres))
    with pytest.raises(ValueError, match="radius"):
        SetAbstractionConfig(4, 0.0)
