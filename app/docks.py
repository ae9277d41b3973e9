"""Side docks: the panel-class swap list and the interpolation slider.

Docks hold no logic: they show the document's state and emit what the user asked for;
the main window runs it (on the worker thread) and pushes the undo commands.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QSignalBlocker, Qt, Signal
from PySide6.QtWidgets import (
    QComboBox,
    QDockWidget,
    QGridLayout,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSlider,
    QVBoxLayout,
    QWidget,
)

from nsm_core.panels import Registry, load_registry

from .files import example_files

NONE_VARIANT = "— none —"


def template_types() -> tuple[str, ...]:
    """Template type names (empty when the template library is unavailable)."""
    try:
        from nsm_core.templates import TEMPLATE_TYPES
    except ImportError:
        return ()
    return tuple(TEMPLATE_TYPES)


def group_variants(group: str, reg: Registry | None = None) -> list[str]:
    """Template types that contain panels of `group` (the choices for a swap)."""
    reg = reg or load_registry()
    out = []
    for t in template_types():
        r = reg.resolve_type(t)
        if r is not None and group in reg.type_groups(r):
            out.append(t)
    return out


class SwapDock(QDockWidget):
    """One row per basic panel group: its title and a variant combo (or none).

    Signal swap_requested(group, variant) with variant '' for "remove the group".
    """

    swap_requested = Signal(str, str)

    def __init__(self, parent=None):
        super().__init__("Panel groups", parent)
        self.setObjectName("swap_dock")
        self.reg = load_registry()
        body = QWidget(self)
        outer = QVBoxLayout(body)
        self.note = QLabel("Swap a basic panel group for another garment's version.")
        self.note.setWordWrap(True)
        self.note.setStyleSheet("color: #555;")
        outer.addWidget(self.note)
        grid = QGridLayout()
        grid.setColumnStretch(1, 1)
        self.combos: dict[str, QComboBox] = {}
        for row, group in enumerate(self.reg.group_names):
            label = QLabel(self.reg.group_titles.get(group, group))
            label.setToolTip(group)
            combo = QComboBox()
            combo.addItem(NONE_VARIANT, "")
            for v in group_variants(group, self.reg):
                combo.addItem(v, v)
            combo.setObjectName(f"swap_{group}")
            combo.activated.connect(lambda _i, g=group: self._on_activated(g))
            grid.addWidget(label, row, 0)
            grid.addWidget(combo, row, 1)
            self.combos[group] = combo
        outer.addLayout(grid)
        outer.addStretch(1)
        self.setWidget(body)

    def refresh(self, present: dict[str, str | None]) -> None:
        """Show each group's current variant: {group: variant or None (present, unknown)};
        groups missing from `present` are absent."""
        for group, combo in self.combos.items():
            with QSignalBlocker(combo):
                if group not in present:
                    combo.setCurrentIndex(0)
                    continue
                v = present[group] or "__current__"  # present, variant unknown
                i = combo.findData(v)
                if i < 0:
                    combo.addItem("(current)" if v == "__current__" else v, v)
                    i = combo.count() - 1
                combo.setCurrentIndex(i)

    def set_available(self, on: bool, reason: str = "") -> None:
        """Enable the rows (they need the NSM model)."""
        for combo in self.combos.values():
            combo.setEnabled(on)
        self.note.setText("Swap a basic panel group for another garment's version."
                          if on else reason)

    def _on_activated(self, group: str) -> None:
        data = self.combos[group].currentData()
        if data == "__current__":
            return
        self.swap_requested.emit(group, data or "")


class InterpolationDock(QDockWidget):
    """Choose garment B and mix embeddings: γ = α·γ_A + (1−α)·γ_B.

    Signals: b_requested(kind, value) with kind 'file' (a path, '' to browse) or
    'template' (a type name); alpha_changed(α); apply_requested().
    """

    b_requested = Signal(str, str)
    alpha_changed = Signal(float)
    apply_requested = Signal()

    STEPS = 100

    def __init__(self, parent=None):
        super().__init__("Interpolation", parent)
        self.setObjectName("interp_dock")
        body = QWidget(self)
        lay = QVBoxLayout(body)
        row = QHBoxLayout()
        row.addWidget(QLabel("Garment B:"))
        self.source = QComboBox()
        self.source.setObjectName("interp_source")
        self.source.addItem("Choose…", None)
        for p in example_files():
            self.source.addItem(f"example: {p.stem}", ("file", str(p)))
        for t in template_types():
            self.source.addItem(f"template: {t}", ("template", t))
        self.source.addItem("Open file…", ("file", ""))
        self.source.activated.connect(self._on_source)
        row.addWidget(self.source, 1)
        lay.addLayout(row)
        self.b_label = QLabel("No garment B loaded.")
        self.b_label.setWordWrap(True)
        self.b_label.setStyleSheet("color: #555;")
        lay.addWidget(self.b_label)
        srow = QHBoxLayout()
        srow.addWidget(QLabel("B"))
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setObjectName("interp_slider")
        self.slider.setRange(0, self.STEPS)
        self.slider.setValue(self.STEPS)
        self.slider.setEnabled(False)
        self.slider.valueChanged.connect(self._on_slider)
        srow.addWidget(self.slider, 1)
        srow.addWidget(QLabel("A"))
        lay.addLayout(srow)
        self.alpha_label = QLabel("α = 1.00 (the current garment)")
        lay.addWidget(self.alpha_label)
        self.apply_button = QPushButton("Apply as current pattern")
        self.apply_button.setEnabled(False)
        self.apply_button.clicked.connect(self.apply_requested)
        lay.addWidget(self.apply_button)
        lay.addStretch(1)
        self.setWidget(body)

    @property
    def alpha(self) -> float:
        """α in [0, 1] (1: garment A, the document)."""
        return self.slider.value() / self.STEPS

    def set_alpha(self, alpha: float) -> None:
        """Move the slider (emits alpha_changed)."""
        self.slider.setValue(int(round(alpha * self.STEPS)))

    def set_b(self, name: str | None, ready: bool) -> None:
        """Show which B is loaded; `ready` enables the slider (both embeddings known)."""
        self.b_label.setText(f"B: {name}" if name else "No garment B loaded.")
        self.slider.setEnabled(ready)
        self.apply_button.setEnabled(ready and self.alpha < 1.0)

    def reset(self) -> None:
        """Back to α = 1 (the document) without emitting."""
        with QSignalBlocker(self.slider):
            self.slider.setValue(self.STEPS)
        self._label()
        self.apply_button.setEnabled(False)

    def set_available(self, on: bool, reason: str = "") -> None:
        """Enable the dock (it needs the NSM model)."""
        self.source.setEnabled(on)
        if on:
            self.b_label.setText("No garment B loaded.")
        else:
            self.slider.setEnabled(False)
            self.apply_button.setEnabled(False)
            self.b_label.setText(reason)

    def _label(self) -> None:
        a = self.alpha
        what = "the current garment" if a == 1 else "garment B" if a == 0 else \
            f"{a:.0%} A, {1 - a:.0%} B"
        self.alpha_label.setText(f"α = {a:.2f} ({what})")

    def _on_slider(self, _value: int) -> None:
        self._label()
        self.apply_button.setEnabled(self.slider.isEnabled() and self.alpha < 1.0)
        self.alpha_changed.emit(self.alpha)

    def _on_source(self, _index: int) -> None:
        data = self.source.currentData()
        if data is None:
            return
        kind, value = data
        self.b_requested.emit(kind, value)


def short_name(path: str | Path) -> str:
    """A file's stem for labels."""
    return Path(path).stem
