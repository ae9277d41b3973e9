"""The four NSM losses on batches of UV-position maps, all in cm (L_nor unitless).

Shapes: maps Y (P, 3, R, R) cm, one per panel; masks M (P, R, R) bool; texel size
s (P,) cm. Each term is a mean (over masked texels, neighbour pairs or stitch samples),
so its size does not depend on the resolution or the batch, and the weights stay
meaningful between 64² and 128².

- L_rec: masked L1, mean over masked texels of Σ_xyz |Y − Ŷ|.
- L_inn: mean over mask-interior neighbour pairs (both texels inside the mask, rows and
  columns) of | ‖Y[i,j] − Y[i+1,j]‖ − s | (resp. [i, j+1]): a flat panel keeps its size.
- L_int: mean over stitch samples of Σ_xyz |Y_a(u_a) − Y_b(u_b)|, both maps bilinearly
  sampled (grid_sample, align_corners=False: texel centres at (k + 0.5)/R, matching
  SlotFrame.to_unit) at the paired UV points of the two stitched edges.
- L_nor: mean over texels whose i- and j-neighbours are masked of 1 − cos(N, N̂), N the
  cross product of the i and j finite differences of Y. The paper writes −cos; the
  constant 1 changes no gradient and makes a perfect match read 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch

_EPS = 1e-8


@dataclass
class LossWeights:
    """Weights of the four terms (the paper's defaults)."""

    rec: float = 1.0
    inn: float = 1e-3
    int: float = 1e-4
    nor: float = 1e-2

    def to_dict(self) -> dict[str, float]:
        """{term: weight}."""
        return asdict(self)

    def total(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        """The weighted sum of the four terms (what training minimises)."""
        return sum(getattr(self, k) * terms[k] for k in self.to_dict())


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of `values` where `mask`; 0 (with a graph) when the mask is empty."""
    m = mask.to(values.dtype)
    return (values * m).sum() / m.sum().clamp_min(1.0)


def _safe_norm(v: torch.Tensor, dim: int) -> torch.Tensor:
    """‖v‖ along `dim` with a finite gradient at 0 (sqrt(Σv² + ε))."""
    return torch.sqrt((v * v).sum(dim) + _EPS)


def rec_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """L_rec: mean over masked texels of Σ_xyz |pred − target|, cm."""
    return _masked_mean((pred - target).abs().sum(1), mask)


def inn_loss(pred: torch.Tensor, mask: torch.Tensor, texel_cm: torch.Tensor) -> torch.Tensor:
    """L_inn: mean | ‖ΔY‖ − s | over row and column neighbour pairs inside the mask, cm."""
    s = texel_cm.to(pred.dtype)[:, None, None]
    di = _safe_norm(pred[:, :, 1:, :] - pred[:, :, :-1, :], 1)  # (P, R−1, R)
    dj = _safe_norm(pred[:, :, :, 1:] - pred[:, :, :, :-1], 1)  # (P, R, R−1)
    mi, mj = _pair_masks(mask)
    total = ((di - s).abs() * mi).sum() + ((dj - s).abs() * mj).sum()
    return total / (mi.sum() + mj.sum()).clamp_min(1).to(pred.dtype)


def _pair_masks(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Row (P, R−1, R) and column (P, R, R−1) neighbour pairs with both texels masked."""
    return mask[:, 1:, :] & mask[:, :-1, :], mask[:, :, 1:] & mask[:, :, :-1]


def _normal_mask(mask: torch.Tensor, normal: torch.Tensor) -> torch.Tensor:
    """(P, R−1, R−1) texels L_nor averages over: both forward neighbours masked and a unit
    normal baked there."""
    gt = normal[:, :, :-1, :-1]
    m = mask[:, :-1, :-1] & mask[:, 1:, :-1] & mask[:, :-1, 1:]
    return m & ((gt * gt).sum(1) > 0.5)


def sample_maps(maps: torch.Tensor, panel: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Bilinear samples (S, k, 3) of maps (P, 3, R, R), R ≥ 2, at grid_sample coords uv
    (S, k, 2) in [−1, 1] (x right, y down) of panel `panel[s]` (S,).

    What `F.grid_sample(maps[panel], uv, align_corners=False, padding_mode="border")`
    gives (texel centres at (k + 0.5)/R, outside points clamped to the border), but
    gathering the four texels of each point from the maps themselves: grid_sample needs
    a copy of a whole map per stitch, and its backward as many full-size gradients.
    """
    p, c, h, w = maps.shape
    uv = uv.to(maps.dtype)
    x = (((uv[..., 0] + 1) * w - 1) / 2).clamp(0, w - 1)
    y = (((uv[..., 1] + 1) * h - 1) / 2).clamp(0, h - 1)
    x0 = x.floor().clamp(max=w - 2)  # the last column interpolates from its left neighbour
    y0 = y.floor().clamp(max=h - 2)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    flat = maps.permute(0, 2, 3, 1).reshape(p * h * w, c)
    i00 = panel[:, None] * (h * w) + y0.long() * w + x0.long()  # (S, k)
    top = flat[i00] * (1 - fx) + flat[i00 + 1] * fx
    bottom = flat[i00 + w] * (1 - fx) + flat[i00 + w + 1] * fx
    return top * (1 - fy) + bottom * fy


def int_loss(pred: torch.Tensor, panel_a: torch.Tensor, uv_a: torch.Tensor,
             panel_b: torch.Tensor, uv_b: torch.Tensor) -> torch.Tensor:
    """L_int: mean over stitch samples of Σ_xyz |Y_a(uv_a) − Y_b(uv_b)|, cm.

    `panel_a`, `panel_b` (S,) index the panels of the two sides of S stitches, `uv_a`,
    `uv_b` (S, k, 2) their paired sample points (grid_sample coords).
    """
    if len(panel_a) == 0:
        return pred.sum() * 0.0
    # Both sides in one lookup: one flattened copy of the maps instead of two.
    y = sample_maps(pred, torch.cat([panel_a, panel_b]), torch.cat([uv_a, uv_b]))
    ya, yb = y.split(len(panel_a))
    return (ya - yb).abs().sum(-1).mean()


def finite_difference_normals(y: torch.Tensor) -> torch.Tensor:
    """Unnormalised normals (P, 3, R−1, R−1) at texels (i, j), i, j < R−1:
    (Y[i+1,j] − Y[i,j]) × (Y[i,j+1] − Y[i,j]).

    Rows go down the frame (−v) and columns right (+u), so on a counter-clockwise panel
    (every panel in its canonical layout) this is ∂Y/∂u × ∂Y/∂v: the outward normal the
    baked normal maps carry.
    """
    a0, a1, a2 = (y[:, :, 1:, :-1] - y[:, :, :-1, :-1]).unbind(1)
    b0, b1, b2 = (y[:, :, :-1, 1:] - y[:, :, :-1, :-1]).unbind(1)
    # Written out: torch.cross on (P, 3, ·, ·) maps is ~5× slower, forward and backward.
    return torch.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], 1)


def nor_loss(pred: torch.Tensor, normal: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """L_nor: mean of 1 − cos(N, N̂) over texels with both forward neighbours masked."""
    n = finite_difference_normals(pred)
    gt = normal[:, :, :-1, :-1].to(pred.dtype)
    m = _normal_mask(mask, normal)
    cos = (n * gt).sum(1) / (_safe_norm(n, 1) * _safe_norm(gt, 1))
    return _masked_mean(1.0 - cos, m)


def nsm_losses(pred: torch.Tensor, batch: dict, weights: LossWeights | None = None
               ) -> dict[str, torch.Tensor]:
    """All terms and their weighted sum `total` for a collated batch (see model.data)."""
    w = weights or LossWeights()
    terms = {
        "rec": rec_loss(pred, batch["target"], batch["mask"]),
        "inn": inn_loss(pred, batch["mask"], batch["texel_cm"]),
        "int": int_loss(pred, batch["stitch_a"], batch["uv_a"], batch["stitch_b"],
                        batch["uv_b"]),
        "nor": nor_loss(pred, batch["normal"], batch["mask"]),
    }
    terms["total"] = w.total(terms)
    return terms


def loss_counts(batch: dict) -> dict[str, float]:
    """How many items each term of `nsm_losses` averages over in `batch` (masked texels,
    neighbour pairs, stitch samples, normal texels): a distributed step weighs each
    rank's means by them, which makes it the mean over the whole global batch."""
    mi, mj = _pair_masks(batch["mask"])
    return {"rec": float(batch["mask"].sum()), "inn": float(mi.sum() + mj.sum()),
            "int": float(batch["uv_a"].shape[0] * batch["uv_a"].shape[1]),
            "nor": float(_normal_mask(batch["mask"], batch["normal"]).sum())}
