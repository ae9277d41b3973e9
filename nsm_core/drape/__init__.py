"""Drape: panel triangulation (box mesh), Newton Style3D cloth simulation, quality filter."""

from .boxmesh import DEFAULT_EDGE_LENGTH, BoxMesh, build_box_mesh
from .quality import QualityReport, QualityThresholds, check_drape, edge_stretch, seam_gap
from .sdf import MeshSignedDistance
from .sim import (
                  DrapeCancelled,
                  DrapeConfig,
                  DrapeError,
                  DrapeResult,
                  drape_pattern,
                  load_init_mesh,
                  simulate,
)

__all__ = [
    "DEFAULT_EDGE_LENGTH", "BoxMesh", "build_box_mesh",
    "QualityReport", "QualityThresholds", "check_drape", "edge_stretch", "seam_gap",
    "MeshSignedDistance",
    "DrapeCancelled", "DrapeConfig", "DrapeError", "DrapeResult", "drape_pattern",
    "load_init_mesh", "simulate",
]
