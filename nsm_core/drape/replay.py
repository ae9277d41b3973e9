"""Simulation frames replayed from a captured Warp graph.

Warp (1.19) records a CPU capture without running it: the kernels, BVH refits and
reductions of one frame, launched again from the graph in the same order, give the same
positions bit for bit without Python's per-launch cost (14 % of a VBD pre-drape, 10 % of a
Style3D drape).
"""

from __future__ import annotations

from collections.abc import Callable


def frame_graph(wp, device, graphs: dict[int, object], state, record: Callable[[], object]):
    """The captured graph of one frame starting at `state` (recorded by calling `record()`
    under a Warp capture, which records without running), or None when this Warp or device
    cannot capture it (the frame then runs plainly). `graphs` caches one graph per start
    state (a frame of an odd number of substeps ends on the other state)."""
    key = id(state)
    if key not in graphs:
        try:
            wp.capture_begin(device=device)
        except (RuntimeError, TypeError, ValueError):
            graphs[key] = None
            return None
        recorded = False
        try:
            record()
            recorded = True
        except (RuntimeError, ValueError, TypeError, NotImplementedError):
            pass  # something in the frame cannot be captured: it runs plainly
        finally:
            graph = wp.capture_end(device=device)  # closed whatever happened
        graphs[key] = graph if recorded else None
    return graphs[key]


__all__ = ["frame_graph"]
