"""SLAP's modified PointNet++ set-abstraction layer: given centres, radius neighbourhoods, shared MLP, max-pool.

PointNet++ picks its centres by farthest point sampling, so the number of centres is fixed and
small details can fall between them. SLAP instead takes the centres as given: the evenly
voxel-downsampled set P, whose spacing is a guaranteed resolution. For every centre the layer
gathers up to ``k`` points of the (denser) source cloud within ``radius``, feeds each neighbour's
features together with its offset from the centre (in units of the radius) through a shared MLP,
and max-pools over the neighbours. Neighbourhoods are padded to ``k`` and the padding is masked.

Speed on a laptop CPU matters more than anything else here, so:

* the neighbour search is a KD-tree (scipy) query of the ``k`` nearest points capped at the
  radius, with a chunked brute-force torch search as the fallback; it runs without gradients;
* the MLP's first layer is applied once per *source point* and then gathered, instead of once per
  (centre, neighbour) pair. This is exact: ``W [f_j, (x_j - c_i) / r] + b`` equals
  ``(W_f f_j + W_x x_j / r) - W_x c_i / r + b``, and it removes the widest matrix product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

NEIGHBOUR_SEARCHES = ("kdtree", "torch")


@dataclass(frozen=True)
class SetAbstractionConfig:
    """One modified set-abstraction layer.

    Fields:
        in_features: per-point feature channels of the source cloud (e.g. rgb + mask = 4), not
            counting the 3 relative-position channels the layer adds itself.
        radius: neighbourhood radius in metres.
        max_neighbours: k, the most neighbours gathered per centre (the nearest ones within the
            radius); fewer are padded and masked.
        hidden: widths of the shared MLP; the last one is the output feature width.
        search: "kdtree" (scipy cKDTree, fastest on CPU) or "torch" (chunked brute force).
    """

    in_features: int
    radius: float
    max_neighbours: int = 16
    hidden: tuple[int, ...] = (32, 64)
    search: str = "kdtree"

    def __post_init__(self) -> None:
        if self.in_features < 0:
            raise ValueError(f"in_features must be >= 0, got {self.in_features}")
        if not self.radius > 0:
            raise ValueError(f"radius must be positive (m), got {self.radius}")
        if self.max_neighbours < 1:
            raise ValueError(f"max_neighbours must be >= 1, got {self.max_neighbours}")
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"hidden must be a non-empty tuple of positive widths, got {self.hidden}")
        if self.search not in NEIGHBOUR_SEARCHES:
            raise ValueError(f"unknown search {self.search!r}; accepted: {', '.join(NEIGHBOUR_SEARCHES)}")

    @property
    def out_features(self) -> int:
        return self.hidden[-1]


def ball_query(source: torch.Tensor, centres: torch.Tensor, radius: float, k: int,
               search: str = "kdtree") -> tuple[torch.Tensor, torch.Tensor]:
    """The up-to-``k`` nearest source points within ``radius`` of every centre.

    Returns ``(index, valid)``: (M, k) int64 indices into ``source`` and an (M, k) bool mask, nearest
    first. Padded slots repeat the centre's nearest neighbour (as PointNet++'s ball query does), so
    a max-pool over all k slots needs no mask; a centre with no point in range has an all-False row
    (and index 0).
    """
    m, n = len(centres), len(source)
    if m == 0 or n == 0:
        return torch.zeros((m, k), dtype=torch.long), torch.zeros((m, k), dtype=torch.bool)
    kk = min(k, n)
    if search == "kdtree":
        from scipy.spatial import cKDTree

        src = source.detach().cpu().numpy().astype(np.float64)
        dist, idx = cKDTree(src).query(centres.detach().cpu().numpy().astype(np.float64), k=kk,
                                       distance_upper_bound=radius)
        dist, idx = dist.reshape(m, kk), idx.reshape(m, kk)
        valid = np.isfinite(dist)
        index = torch.from_numpy(np.where(valid, idx, 0).astype(np.int64))
        valid_t = torch.from_numpy(valid)
    elif search == "torch":
        index_parts, valid_parts = [], []
        with torch.no_grad():
            chunk = max(1, 2_000_000 // n)
            for start in range(0, m, chunk):
                d2 = torch.cdist(centres[start:start + chunk], source).square_()
                d2_k, i_k = torch.topk(d2, kk, dim=1, largest=False)
                ok = d2_k <= radius * radius
                index_parts.append(torch.where(ok, i_k, torch.zeros_like(i_k)))
                valid_parts.append(ok)
        index, valid_t = torch.cat(index_parts), torch.cat(valid_parts)
    else:
        raise ValueError(f"unknown search {search!r}; accepted: {', '.join(NEIGHBOUR_SEARCHES)}")
    if kk < k:
        pad = k - kk
        index = torch.cat([index, torch.zeros((m, pad), dtype=torch.long)], dim=1)
        valid_t = torch.cat([valid_t, torch.zeros((m, pad), dtype=torch.bool)], dim=1)
    index = torch.where(valid_t, index, index[:, :1])  # nearest first: slot 0 is valid when any is
    return index, valid_t


class SetAbstraction(nn.Module):
    """Features at given centres from the radius neighbourhoods of a source cloud (one scene).

    ``forward(source_xyz (N, 3), source_features (N, C), centres (M, 3)) -> (M, out_features)``.
    Centres with no neighbour in range get zeros. ``neighbours`` may pass a precomputed
    `ball_query` result (same radius and k) to share one search between layers.
    """

    def __init__(self, config: SetAbstractionConfig) -> None:
        super().__init__()
        self.config = config
        widths = (config.in_features + 3, *config.hidden)
        self.first = nn.Linear(widths[0], widths[1])
        rest: list[nn.Module] = []
        for a, b in zip(widths[1:-1], widths[2:], strict=True):
            rest += [nn.ReLU(inplace=True), nn.Linear(a, b)]
        self.rest = nn.Sequential(*rest)

    def forward(self, source_xyz: torch.Tensor, source_features: torch.Tensor, centres: torch.Tensor,
                neighbours: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        cfg = self.config
        if source_features.shape != (len(source_xyz), cfg.in_features):
            raise ValueError(f"source_features must be ({len(source_xyz)}, {cfg.in_features}), "
                             f"got {tuple(source_features.shape)}")
        index, valid = neighbours if neighbours is not None else ball_query(
            source_xyz, centres, cfg.radius, cfg.max_neighbours, cfg.search)
        w = self.first.weight  # (H, C + 3): feature columns first, then the relative position
        w_f, w_x = w[:, :cfg.in_features], w[:, cfg.in_features:]
        inv_r = 1.0 / cfg.radius
        per_point = source_features @ w_f.T + (source_xyz * inv_r) @ w_x.T  # (N, H)
        per_centre = (centres * inv_r) @ w_x.T - self.first.bias  # (M, H)
        h = per_point[index] - per_centre[:, None, :]  # (M, k, H)
        if len(self.rest):
            h = self.rest(h)  # starts with an in-place ReLU: h is a fresh tensor nothing else needs
        # padded slots repeat the nearest neighbour, so they cannot change the max
        h = h.amax(dim=1)
        return h * valid[:, :1].to(h.dtype)
