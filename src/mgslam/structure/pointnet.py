"""The paper's colour model: a PointNet++ (Qi et al. 2017) regressor of colour from position.

Written in PyTorch here (CPU): two set-abstraction levels (farthest-point sampling, k-nearest
grouping, a shared MLP on relative and absolute positions, max pooling) and two
feature-propagation levels (inverse-distance interpolation of the coarse features back to the
points, skip connections, MLPs), then a per-point head with a sigmoid RGB output. It is trained
per surface on the observed Gaussians (in-plane positions normalised to the surface's boundary →
their colours, L1 loss, Adam), in random batches of ``batch`` Gaussians for ``epochs`` passes
(paper: 1e4, 25), stopping at the first step past ``budget_s`` seconds of wall time. Prediction
runs the new positions through the network in sets of the same size, half new positions and half observed ones
(so the point sets look like the training sets), and keeps the new positions' outputs.
"""

from __future__ import annotations

import itertools
import time

import numpy as np
import torch
from torch import nn


def farthest_points(xy: torch.Tensor, m: int, generator: torch.Generator) -> torch.Tensor:
    """Indices (m,) of ``m`` farthest-point samples of N×2 ``xy`` (first one random)."""
    n = xy.shape[0]
    m = min(m, n)
    chosen = torch.empty(m, dtype=torch.long)
    dist = torch.full((n,), float("inf"))
    current = int(torch.randint(n, (1,), generator=generator))
    for i in range(m):
        chosen[i] = current
        dist = torch.minimum(dist, ((xy - xy[current]) ** 2).sum(dim=1))
        current = int(torch.argmax(dist))
    return chosen


def _mlp(*widths: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in itertools.pairwise(widths):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class SetAbstraction(nn.Module):
    """Samples ``n_centres`` centres, groups each one's ``k`` nearest points, MLP + max pool."""

    def __init__(self, n_centres: int, k: int, in_features: int, widths: tuple[int, ...]) -> None:
        super().__init__()
        self.n_centres, self.k = n_centres, k
        self.mlp = _mlp(in_features + 4, *widths)

    def forward(self, xy, features, generator):
        centres = xy[farthest_points(xy, self.n_centres, generator)]
        k = min(self.k, xy.shape[0])
        neighbours = torch.cdist(centres, xy).topk(k, largest=False).indices  # M×k
        grouped = [xy[neighbours] - centres[:, None], centres[:, None].expand(-1, k, -1)]
        if features is not None:
            grouped.append(features[neighbours])
        return centres, self.mlp(torch.cat(grouped, dim=-1)).max(dim=1).values


class FeaturePropagation(nn.Module):
    """Interpolates coarse features to fine points (3 nearest, inverse distance), concat skip, MLP."""

    def __init__(self, in_features: int, widths: tuple[int, ...]) -> None:
        super().__init__()
        self.mlp = _mlp(in_features, *widths)

    def forward(self, fine_xy, coarse_xy, coarse_features, skip):
        k = min(3, coarse_xy.shape[0])
        dist, idx = torch.cdist(fine_xy, coarse_xy).topk(k, largest=False)
        weights = 1.0 / (dist + 1e-8)
        weights = weights / weights.sum(dim=1, keepdim=True)
        interpolated = (coarse_features[idx] * weights[..., None]).sum(dim=1)
        return self.mlp(torch.cat([interpolated, skip], dim=-1))


class PointNet2Colour(nn.Module):
    """N×2 normalised positions → N×3 RGB in (0, 1) (one point set at a time)."""

    def __init__(self) -> None:
        super().__init__()
        self.sa1 = SetAbstraction(512, 16, 0, (32, 64))
        self.sa2 = SetAbstraction(128, 16, 64, (64, 128))
        self.fp2 = FeaturePropagation(128 + 64, (128,))
        self.fp1 = FeaturePropagation(128 + 2, (64, 64))
        self.head = nn.Linear(64, 3)

    def forward(self, xy: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        c1, f1 = self.sa1(xy, None, generator)
        c2, f2 = self.sa2(c1, f1, generator)
        f1 = self.fp2(c1, c2, f2, f1)
        return torch.sigmoid(self.head(self.fp1(xy, c1, f1, xy)))


def pointnet_colours(
    observed_xy: np.ndarray,
    observed_rgb: np.ndarray,
    query_xy: np.ndarray,
    *,
    epochs: int,
    batch: int,
    budget_s: float,
    seed: int,
) -> tuple[np.ndarray, dict]:
    """K×3 colours of ``query_xy`` from a PointNet++ trained on the observed points; and its stats.

    Stats: ``epochs`` and ``steps`` done, ``train_s``, ``final_l1`` (last batch's mean L1 loss).
    """
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    lo, hi = observed_xy.min(axis=0), observed_xy.max(axis=0)
    scale = np.maximum(hi - lo, 1e-6).max() / 2

    def normalise(xy):
        return torch.as_tensor((xy - (lo + hi) / 2) / scale, dtype=torch.float32)

    xy, rgb = normalise(observed_xy), torch.as_tensor(observed_rgb, dtype=torch.float32)
    model = PointNet2Colour()
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    start, steps, done, loss = time.perf_counter(), 0, 0, torch.zeros(())
    for _epoch in range(epochs):
        order = torch.randperm(len(xy), generator=generator)
        for first in range(0, len(xy), batch):
            ids = order[first : first + batch]
            loss = (model(xy[ids], generator) - rgb[ids]).abs().mean()
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            steps += 1
            if time.perf_counter() - start > budget_s:
                break
        else:
            done += 1
            continue
        break
    train_s = time.perf_counter() - start
    out = np.zeros((len(query_xy), 3))
    half = max(batch // 2, 1)
    with torch.no_grad():
        query = normalise(query_xy)
        for first in range(0, len(query), half):
            chunk = query[first : first + half]
            context = xy[torch.randperm(len(xy), generator=generator)[:half]]
            out[first : first + len(chunk)] = model(torch.cat([chunk, context]), generator)[
                : len(chunk)
            ].numpy()
    return out, {"epochs": done, "steps": steps, "train_s": train_s, "final_l1": float(loss.detach())}
