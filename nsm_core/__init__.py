"""NSM Studio core: sewing patterns, data engine, Neural Sewing Machine model. No Qt here."""

__version__ = "0.1.0"
