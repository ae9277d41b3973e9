"""Stand-ins for the trained pipeline and the cloth simulator, so the GUI tests need no
weights and no solver time.

`FakeGarmentModel` has `nsm_core.pipeline.GarmentModel`'s methods. Its "embedding" is
every panel vertex in panel order, and its mesh is the pattern's flat 3D placement (the
box mesh at rest): edits, interpolation and swaps change the mesh exactly where the
pattern changes, which is what the tests check.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from nsm_core.drape import DrapeCancelled, build_box_mesh
from nsm_core.drape.transfer import readout_from_box
from nsm_core.errors import UnsupportedPanelError
from nsm_core.panels import slots_of, supported_panels
from nsm_core.pattern.geometry import panel_outline
from nsm_core.pattern.model import SewingPattern
from nsm_core.readout import ReadoutMesh

EDGE_CM = 3.0  # coarse box mesh: fast, still resolves a vertex drag


@dataclass
class FakeMeshResult:
    """Like pipeline.MeshResult."""

    readout: ReadoutMesh
    timings: dict[str, float]
    pattern: SewingPattern


@dataclass
class FakeGarmentModel:
    """GarmentModel's API on top of the box mesh; counts calls; optional delay per mesh."""

    delay_s: float = 0.0
    calls: dict[str, int] = field(default_factory=dict)

    @classmethod
    def from_assets(cls) -> FakeGarmentModel:
        """As GarmentModel.from_assets (never fails)."""
        return cls()

    def _count(self, name: str) -> None:
        self.calls[name] = self.calls.get(name, 0) + 1

    def encode(self, pattern: SewingPattern) -> np.ndarray:
        """γ: all vertex coordinates, panel by panel (float32)."""
        self._count("encode")
        _, bad = supported_panels(pattern)
        if bad:
            raise UnsupportedPanelError(bad)
        return np.concatenate([p.vertices.ravel() for p in pattern.panels.values()]
                              ).astype(np.float32)

    def decode(self, gamma: np.ndarray) -> tuple[dict, dict]:
        """No maps: the fake never needs them."""
        self._count("decode")
        return {}, {}

    def pattern_from_gamma(self, gamma: np.ndarray, template: SewingPattern) -> SewingPattern:
        """The template with its vertices taken from γ."""
        out = template.copy()
        g = np.asarray(gamma, dtype=np.float64)
        i = 0
        for p in out.panels.values():
            n = p.vertices.size
            p.vertices = g[i:i + n].reshape(-1, 2).copy()
            i += n
        return out

    def mesh(self, pattern_or_gamma, template: SewingPattern | None = None) -> FakeMeshResult:
        """The box mesh at rest of the pattern (or of γ on `template`)."""
        self._count("mesh")
        t0 = time.perf_counter()
        if isinstance(pattern_or_gamma, SewingPattern):
            pattern = pattern_or_gamma
            self.encode(pattern)
        else:
            pattern = self.pattern_from_gamma(pattern_or_gamma, template)
        t1 = time.perf_counter()
        if self.delay_s:
            time.sleep(self.delay_s)
        readout = readout_from_box(build_box_mesh(pattern, edge_length=EDGE_CM))
        t2 = time.perf_counter()
        ms = {"encode_ms": (t1 - t0) * 1e3, "decode_ms": 0.0, "readout_ms": (t2 - t1) * 1e3}
        ms["total_ms"] = sum(ms.values())
        return FakeMeshResult(readout, ms, pattern)

    def ghost_outlines(self, pattern: SewingPattern, gamma=None) -> dict[str, np.ndarray]:
        """Each outline shrunk 3% about its centre (visibly different from the pattern)."""
        out = {}
        for name, p in pattern.panels.items():
            pts = panel_outline(p, 8)
            c = pts.mean(0)
            out[name] = c + 0.97 * (pts - c)
        return out

    def interpolate(self, gamma_a: np.ndarray, gamma_b: np.ndarray, alpha: float) -> np.ndarray:
        """α·γ_A + (1−α)·γ_B."""
        return (alpha * np.asarray(gamma_a) + (1 - alpha) * np.asarray(gamma_b)
                ).astype(np.float32)

    def swap_group(self, pattern: SewingPattern, group: str, variant: str | None
                   ) -> SewingPattern:
        """Drop the group's panels (and their stitches); add `variant`'s default ones."""
        self._count("swap_group")
        slots = slots_of(pattern)
        drop = {n for n, a in slots.items() if a.group == group}
        out = pattern.copy()
        out.panels = {n: p for n, p in out.panels.items() if n not in drop}
        out.stitches = [s for s in out.stitches if s.a.panel not in drop
                        and s.b.panel not in drop]
        if variant:
            from nsm_core.templates import default_pattern

            src = default_pattern(variant)
            add = {n for n, a in slots_of(src).items() if a.group == group}
            for n in src.panels:
                if n in add:
                    out.panels[n] = src.panels[n].copy()
            out.stitches += [s.copy() for s in src.stitches
                             if (s.a.panel in add or s.b.panel in add)
                             and s.a.panel in out.panels and s.b.panel in out.panels]
        return out


@dataclass
class FakeDrapeResult:
    """The fields of DrapeResult the app reads."""

    box: object
    positions: np.ndarray
    wall_seconds: float
    sim_seconds: float
    quality: object = None


class FakeDrape:
    """drape_pattern's signature: records its call, reports progress, honours cancel.

    The "draped" positions are the start positions moved 1 cm down. With `block`, it
    waits (polling cancel) until cancelled.
    """

    def __init__(self, block: bool = False):
        self.block = block
        self.calls: list[dict] = []

    def __call__(self, pattern, init_mesh=None, sim_seconds=None, progress=None, cancel=None,
                 **kw):
        box = build_box_mesh(pattern)
        self.calls.append({"init": None if init_mesh is None else np.asarray(init_mesh),
                           "sim_seconds": sim_seconds, "n": box.n_vertices, "box": box})
        start = box.vertices if init_mesh is None else np.asarray(init_mesh)
        for k in range(1, 6):
            if cancel is not None and cancel():
                raise DrapeCancelled("drape cancelled")
            if progress is not None:
                progress(k / 5, f"frame {k}")
            time.sleep(0.01)
        while self.block:
            if cancel is not None and cancel():
                raise DrapeCancelled("drape cancelled")
            time.sleep(0.01)
        return FakeDrapeResult(box, start + np.array([0.0, -1.0, 0.0]), 0.05,
                               sim_seconds or 1.0)


@dataclass
class FakePhysicsResult:
    """The fields of physics_path.PhysicsMeshResult the app reads."""

    readout: ReadoutMesh
    cached: bool = False
    accepted: bool = True


class FakePhysics:
    """physics_mesh's signature: the whole pattern's flat placement, with progress."""

    def __init__(self):
        self.calls: list[str] = []

    def __call__(self, pattern, progress=None, cancel=None, **kw):
        self.calls.append(pattern.name)
        for k in range(1, 4):
            if cancel is not None and cancel():
                raise DrapeCancelled("drape cancelled")
            if progress is not None:
                progress(k / 3, f"step {k}")
        return FakePhysicsResult(readout_from_box(build_box_mesh(pattern, edge_length=EDGE_CM)))
