"""The menu / toolbar / shortcut table, as data, wired once by the main window.

Each row names an action: its menu, text, what it calls (a dotted path from the main
window, e.g. "files.open_dialog"), shortcut(s), whether it is a toggle, and the tooltip.
Menus, toolbars and tests all find an action by its key (`window.act[key]`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from PySide6.QtGui import QAction, QKeySequence


@dataclass(frozen=True)
class ActionSpec:
    """One row of the table."""

    key: str
    menu: str  # "&File", "&Edit", …; "" for toolbar-only actions
    text: str
    call: str  # dotted path from the window; toggles get the new state
    shortcut: tuple[Any, ...] = ()
    checkable: bool = False
    checked: bool = False
    tip: str = ""
    toolbar: str = ""  # "pattern" or "viewport" to add it there too
    separator_before: bool = False


SK = QKeySequence.StandardKey
ACTIONS: tuple[ActionSpec, ...] = (
    ActionSpec("open", "&File", "&Open…", "files.open_dialog", (SK.Open,)),
    ActionSpec("import_photo", "&File", "Import &photo…", "files.import_dialog:photo",
               tip="Predict a sewing pattern from one front picture of a garment"),
    ActionSpec("import_mesh", "&File", "Import 3D &garment…", "files.import_dialog:mesh",
               tip="Predict a sewing pattern from a 3D garment mesh"),
    ActionSpec("save", "&File", "&Save", "files.save", (SK.Save,), separator_before=True),
    ActionSpec("save_as", "&File", "Save &As…", "files.save_as_dialog", (SK.SaveAs,)),
    ActionSpec("export", "&File", "&Export…", "files.export_dialog", ("Ctrl+E",),
               tip="Export the garment (OBJ, GLB), the pattern (DXF-AAMA, SVG) or a "
                   "picture of the 3D view"),
    ActionSpec("quit", "&File", "&Quit", "close", (SK.Quit,), separator_before=True),
    ActionSpec("undo", "&Edit", "&Undo", "undo", (SK.Undo,)),
    ActionSpec("redo", "&Edit", "&Redo", "redo", ("Ctrl+Shift+Z", "Ctrl+Y")),
    ActionSpec("symmetric", "&Edit", "S&ymmetric editing", "set_symmetric", ("Ctrl+M",),
               checkable=True, separator_before=True, toolbar="pattern",
               tip="Mirror a drag onto the left/right partner piece (or the other half)"),
    ActionSpec("ghost", "&View", "Model's &view of the pattern", "pattern_view.set_show_ghost",
               checkable=True, checked=True, toolbar="pattern",
               tip="A faint outline of each piece as the model understands it: where it "
                   "departs from yours, the preview is less exact"),
    ActionSpec("quality_pause", "&View", "&Quality mesh when I pause", "quality.set_enabled",
               checkable=True, checked=True,
               tip="When you pause, show the garment from the finer 128² model (where the "
                   "model folder has one); the live preview follows the mouse meanwhile"),
    ActionSpec("fit", "&View", "&Fit pattern", "pattern_view.fit", ("Ctrl+0",),
               toolbar="pattern"),
    ActionSpec("relayout", "&View", "&Lay pieces out again", "pattern_view.relayout",
               toolbar="pattern", tip="Lay the pieces out side by side again"),
    ActionSpec("drape", "&Simulate", "&Drape with physics", "physics.drape", ("Ctrl+D",),
               toolbar="viewport",
               tip="Refine the live preview with about a second of cloth simulation"),
    ActionSpec("scratch", "&Simulate", "Simulate from &scratch", "physics.drape_scratch",
               toolbar="viewport", tip="Drape the flat pieces from rest"),
    ActionSpec("cancel", "&Simulate", "&Cancel simulation", "physics.cancel"),
    ActionSpec("refine_pause", "&Simulate", "&Refine when I pause", "physics.set_refine_on_pause",
               checkable=True, separator_before=True,
               tip="1.5 s after your last edit, refine the preview with physics; the live "
                   "preview takes over again on the next edit"),
    ActionSpec("refine_outside", "&Simulate", "Refine when &outside the model's range",
               "physics.set_refine_outside", checkable=True,
               tip="1.5 s after an edit that takes the design outside what the model was "
                   "trained on, refine it with physics (in range, the live preview stays)"),
    ActionSpec("about", "&Help", "&About NSM Studio", "about"),
)


def resolve(root: Any, call: str) -> Callable[..., Any]:
    """The callable a dotted path names, from `root` ('files.import_dialog:photo' binds
    the argument after the colon)."""
    path, _, arg = call.partition(":")
    obj = root
    for part in path.split("."):
        obj = getattr(obj, part)
    if arg:
        fn = obj
        return lambda *_a: fn(arg)
    return obj


def build_actions(root: Any, parent, specs: tuple[ActionSpec, ...] = ACTIONS
                  ) -> dict[str, QAction]:
    """A QAction per row, connected to what the row names on `root`."""
    out: dict[str, QAction] = {}
    for s in specs:
        a = QAction(s.text, parent)
        keys = [QKeySequence(k) for k in s.shortcut]
        if keys:
            a.setShortcuts(keys)
        fn = resolve(root, s.call)
        if s.checkable:
            a.setCheckable(True)
            a.setChecked(s.checked)
            a.toggled.connect(fn)
        else:
            a.triggered.connect(lambda _c=False, f=fn: f())
        if s.tip:
            a.setToolTip(s.tip)
            a.setStatusTip(s.tip)
        out[s.key] = a
    return out
