"""Decoder D: embedding γ + slot → one UV-position map (3, R, R) cm per present panel.

One network is shared by every slot: the input is γ (the whole garment, so a sleeve
knows the bodice it is sewn to) concatenated with a learned slot embedding. An MLP
trunk turns it into a conditioning vector z; a linear stem makes a `base × base`
feature map; upsampling blocks (nearest ×2, two 3×3 convolutions, GroupNorm, FiLM from
z, SiLU; two coordinate channels so the convolutions know where in the frame they are)
grow it to R × R; a 1×1 convolution gives 3 channels. All panels of all garments of a
batch run as one batch.

A decoder may also take the garment's *drape profile* (`DecoderConfig.profiles`, e.g.
("v1", "v2")): dataset folders draped with other physics settings teach other drapes of
the same design (v1 and v2 drapes of 24 v1 test designs differ by 1.17 cm Chamfer
median, session 13), and a D that is not told which it is asked for learns their average.
A learned embedding of the profile joins γ and the slot embedding at the trunk's input;
without `profile` a garment gets `default_profile`. A config without profiles (every
model file before them) has no such input.

The network predicts normalised positions (Y − μ_slot) / σ: μ_slot (3, R, R) cm is the
slot's mean map (per texel, the mean draped position over the training garments whose
mask covers it; uncovered texels take the nearest covered value), σ cm one global
spread. The head starts near zero, so an untrained D already outputs the mean map and
training learns the residual: that is most of the geometry for free, and a tiny run
converges in steps, not epochs. `forward` returns cm; `set_normalisation` stores μ and σ
as buffers, so they travel in the state dict with the weights.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import torch
import torch.nn.functional as F
from torch import nn

RESOLUTIONS = (32, 64, 128, 256)
HEAD_STD = 1e-2


@dataclass
class DecoderConfig:
    """Architecture of D. `channels[k]` is the width at resolution base·2^k (extended with
    its last value when R needs more levels); `res` is the output resolution R."""

    gamma_dim: int = 130
    n_slots: int = 33
    res: int = 64
    slot_dim: int = 32
    hidden: int = 256
    base: int = 8
    channels: tuple[int, ...] = field(default_factory=lambda: (96, 48, 24, 16))
    # Drape profiles D is told apart (embedding rows, in order); () for no profile input.
    profiles: tuple[str, ...] = ()
    profile_dim: int = 8
    default_profile: str = ""  # the profile a garment gets when none is given

    def __post_init__(self) -> None:
        self.channels = tuple(int(c) for c in self.channels)
        self.profiles = tuple(str(p) for p in self.profiles)
        if len(set(self.profiles)) != len(self.profiles):
            raise ValueError(f"profiles named twice: {self.profiles}")
        if self.profiles:
            self.default_profile = self.default_profile or self.profiles[-1]
            if self.default_profile not in self.profiles:
                raise ValueError(f"default profile {self.default_profile!r} is not one of "
                                 f"{self.profiles}")
        elif self.default_profile:
            raise ValueError("default_profile needs profiles")
        if self.res not in RESOLUTIONS:
            raise ValueError(f"res must be one of {RESOLUTIONS}, got {self.res}")
        if self.base < 1 or self.res % self.base or (self.res // self.base) & (
                self.res // self.base - 1):
            raise ValueError(f"res {self.res} must be base {self.base} times a power of two")

    @property
    def levels(self) -> int:
        """Feature-map resolutions from base to res (inclusive)."""
        return (self.res // self.base).bit_length()

    def widths(self) -> list[int]:
        """Channel width at each level."""
        c = list(self.channels) + [self.channels[-1]] * self.levels
        return c[: self.levels]

    def to_dict(self) -> dict:
        """JSON-friendly dict (for checkpoints)."""
        d = asdict(self)
        d["channels"] = list(self.channels)
        d["profiles"] = list(self.profiles)
        return d

    @property
    def profile_input(self) -> bool:
        """Whether D takes a drape profile per garment."""
        return bool(self.profiles)

    def profile_index(self, name: str | None) -> int:
        """Embedding row of a profile (None: the default); ValueError for an unknown one."""
        name = name or self.default_profile
        if name not in self.profiles:
            known = ", ".join(self.profiles) or "none: this model takes no profile"
            raise ValueError(f"unknown drape profile {name!r} (this model knows {known})")
        return self.profiles.index(name)


@lru_cache(maxsize=16)
def _coords(n: int, device: torch.device, dtype: torch.dtype) -> torch.Tensor:
    """(1, 2, n, n) texel-centre coordinates in [−1, 1] (x right, y down); cached, never
    written to."""
    with torch.inference_mode(False), torch.no_grad():
        t = (torch.arange(n, device=device, dtype=dtype) + 0.5) / n * 2 - 1
        yy, xx = torch.meshgrid(t, t, indexing="ij")
        return torch.stack([xx, yy])[None]


# Row k of the 4-tap kernel sums the 3×3 taps that land on one low-resolution pixel:
# output row 2i + a reads upsampled rows 2i + a − 1 … 2i + a + 1, i.e. low rows i − 1, i
# (a = 0) or i, i + 1 (a = 1); as a transposed convolution (stride 2, padding 1) low row i
# reaches output row o through kernel row o − 2i + 1, whose taps are those below.
_TAPS = torch.tensor([[0.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def upsample_conv3x3(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """conv3×3(nearest×2(x), weight), padding 1, without bias — at 4/9 of the multiply-adds
    and without materialising the upsampled map: (P, I, n, n) → (P, O, 2n, 2n), as one
    transposed convolution with the 4×4 kernel the 3×3 one becomes on the upsampled grid
    (training steps ~2× faster than the four phase convolutions it replaces)."""
    taps = _TAPS.to(device=weight.device, dtype=weight.dtype)
    kernel = torch.einsum("ka,oiab,lb->iokl", taps, weight, taps)  # (I, O, 4, 4)
    return F.conv_transpose2d(x, kernel, stride=2, padding=1)


def _groups(c: int) -> int:
    return max(g for g in (1, 2, 4, 8) if c % g == 0)


class _UpBlock(nn.Module):
    """Nearest ×2 → [conv3×3 → GroupNorm → FiLM(z) → SiLU] ×2; coords join the first conv.

    GroupNorm keeps the activations at unit scale through the stack (without it they
    shrink ~2× per layer and training crawls), but it also wipes out per-panel offsets
    and scales — which is how γ reaches the maps when it enters only at the bottom. So
    each norm is followed by a FiLM scale and shift from the conditioning vector z
    (γ + slot), initialised to the identity. Both act per panel: a panel's map never
    depends on the other panels of its batch.
    """

    def __init__(self, c_in: int, c_out: int, z_dim: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in + 2, c_out, 3, padding=1)
        self.norm1 = nn.GroupNorm(_groups(c_out), c_out, affine=False)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1)
        self.norm2 = nn.GroupNorm(_groups(c_out), c_out, affine=False)
        self.film = nn.Linear(z_dim, 4 * c_out)
        nn.init.normal_(self.film.weight, std=0.1 / z_dim ** 0.5)
        nn.init.zeros_(self.film.bias)
        self.act = nn.SiLU()

    def forward(self, x: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        # conv1(cat[upsample(x), coords]) split in two: the coordinate part is the same map
        # for every panel, and the feature part runs on the low-resolution input.
        c_in = x.shape[1]
        w = self.conv1.weight
        c = _coords(2 * x.shape[-1], x.device, x.dtype)
        h = upsample_conv3x3(x, w[:, :c_in]) + F.conv2d(c, w[:, c_in:], self.conv1.bias,
                                                         padding=1)
        g1, b1, g2, b2 = self.film(z)[:, :, None, None].chunk(4, dim=1)
        x = self.act(self.norm1(h) * (1 + g1) + b1)
        return self.act(self.norm2(self.conv2(x)) * (1 + g2) + b2)


class Decoder(nn.Module):
    """D(γ, slot) → UV-position map (3, R, R) cm."""

    def __init__(self, config: DecoderConfig | None = None):
        super().__init__()
        self.config = cfg = config or DecoderConfig()
        w = cfg.widths()
        self.slot_embedding = nn.Embedding(cfg.n_slots, cfg.slot_dim)
        n_in = cfg.gamma_dim + cfg.slot_dim
        self.profile_embedding: nn.Embedding | None = None
        if cfg.profile_input:
            self.profile_embedding = nn.Embedding(len(cfg.profiles), cfg.profile_dim)
            n_in += cfg.profile_dim
        self.trunk = nn.Sequential(
            nn.Linear(n_in, cfg.hidden), nn.SiLU(),
            nn.Linear(cfg.hidden, cfg.hidden), nn.SiLU())
        self.stem = nn.Linear(cfg.hidden, w[0] * cfg.base * cfg.base)
        for layer in [*self.trunk, self.stem]:
            if isinstance(layer, nn.Linear):  # keep the signal's scale through SiLU layers
                nn.init.kaiming_normal_(layer.weight, nonlinearity="relu")
                nn.init.zeros_(layer.bias)
        self.blocks = nn.ModuleList(_UpBlock(a, b, cfg.hidden) for a, b in itertools.pairwise(w))
        self.head = nn.Conv2d(w[-1], 3, 1)
        # Near zero, not zero: the untrained D outputs the mean map, but gradients still
        # reach every layer from the first step (an all-zero head stalls them for ~40).
        nn.init.normal_(self.head.weight, std=HEAD_STD / w[-1] ** 0.5)
        nn.init.zeros_(self.head.bias)  # type: ignore[arg-type]  # (Conv2d has a bias here)
        # A per-panel affine map of the frame coordinates, straight from z: where the panel
        # sits and how it is stretched is the coarsest thing γ decides, and this path
        # learns it in a few steps (through the convolutions it takes dozens).
        self.affine = nn.Linear(cfg.hidden, 9)
        nn.init.zeros_(self.affine.weight)
        nn.init.zeros_(self.affine.bias)
        self.slot_mean: torch.Tensor  # buffers: (n_slots, 3, R, R) cm, and σ cm
        self.pos_scale: torch.Tensor
        self.register_buffer("slot_mean", torch.zeros(cfg.n_slots, 3, cfg.res, cfg.res))
        self.register_buffer("pos_scale", torch.ones(()))

    def set_normalisation(self, slot_mean: torch.Tensor, scale: float) -> None:
        """Store μ_slot — mean maps (n_slots, 3, R, R) cm, or one mean position per slot
        (n_slots, 3) cm, broadcast — and σ cm of the training maps."""
        m = torch.as_tensor(slot_mean, dtype=torch.float32)
        if m.dim() == 2:
            m = m[:, :, None, None]
        self.slot_mean.copy_(m.expand_as(self.slot_mean))
        self.pos_scale.fill_(float(scale))

    def _inputs(self, gamma: torch.Tensor, garment: torch.Tensor, slot: torch.Tensor,
                profile: torch.Tensor | None) -> torch.Tensor:
        """The trunk's input per panel: γ of its garment, its slot embedding and (with
        profile input) its garment's profile embedding (`profile` (B,) rows, None: the
        default profile); a profile given to a D without profile input is refused."""
        parts = [gamma[garment], self.slot_embedding(slot)]
        if self.profile_embedding is None:
            if profile is not None:
                raise ValueError("this decoder takes no drape profile")
        else:
            if profile is None:
                row = self.config.profile_index(None)
                profile = torch.full((len(gamma),), row, dtype=torch.long, device=gamma.device)
            parts.append(self.profile_embedding(profile)[garment])
        return torch.cat(parts, 1)

    def forward_normalised(self, gamma: torch.Tensor, garment: torch.Tensor,
                           slot: torch.Tensor, profile: torch.Tensor | None = None
                           ) -> torch.Tensor:
        """(P, 3, R, R) normalised maps; γ (B, gamma_dim), garment (P,) into B, slot (P,),
        profile (B,) embedding rows or None (the default profile)."""
        cfg = self.config
        z = self.trunk(self._inputs(gamma, garment, slot, profile))
        x = self.stem(z).view(len(slot), -1, cfg.base, cfg.base)
        for block in self.blocks:
            x = block(x, z)
        # Under a low-precision autocast (training with `precision="bf16"`) only the stack
        # above runs in bfloat16: its 8-bit mantissa would round the output itself to
        # ~0.4 % of σ (a millimetre or so), so the output layers stay float32.
        with torch.autocast(x.device.type, enabled=False):
            x, z = x.float(), z.float()
            a = self.affine(z).view(-1, 3, 3)  # (P, xyz, [u, v, 1])
            c = _coords(cfg.res, x.device, x.dtype)[0]  # (2, R, R)
            coarse = torch.einsum("pkc,cij->pkij", a[:, :, :2], c) + a[:, :, 2, None, None]
            # The 1×1 head as a channel contraction: Conv2d's 1×1 path is ~3× slower on CPU.
            head = torch.einsum("oc,pchw->pohw", self.head.weight[:, :, 0, 0], x)
            return head + self.head.bias[:, None, None] + coarse  # type: ignore[index]

    def forward(self, gamma: torch.Tensor, garment: torch.Tensor, slot: torch.Tensor,
                profile: torch.Tensor | None = None) -> torch.Tensor:
        """(P, 3, R, R) float32 cm: one map per panel; panel p is slot `slot[p]` of garment
        `garment[p]`, whose embedding is γ[garment[p]] (γ: (B, gamma_dim)) and whose drape
        profile is row `profile[garment[p]]` (None: the config's default profile)."""
        out = self.forward_normalised(gamma, garment, slot, profile)
        return out * self.pos_scale + self.slot_mean[slot]
