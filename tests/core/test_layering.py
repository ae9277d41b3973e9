"""nsm_core stays importable without Qt or pyvista, and never imports the app."""

from __future__ import annotations

import ast
from pathlib import Path

import nsm_core

FORBIDDEN = ("PySide6", "pyvista", "pyvistaqt", "app", "shiboken6", "qtpy")


def test_nsm_core_never_imports_gui_modules():
    root = Path(nsm_core.__file__).parent
    bad = []
    for f in root.rglob("*.py"):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            bad.extend(f"{f.relative_to(root)}:{node.lineno} imports {n}"
                       for n in names if n.split(".")[0] in FORBIDDEN)
    assert not bad, "\n".join(bad)
