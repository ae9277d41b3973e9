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

from nsm_core.panels import load_registry
from nsm_core.swap import group_variants

from .files import example_files

NONE_VARIANT = "— none —"
SWAP_NOTE = "Put in another garment's version of a group of pieces (sleeves, hood, skirt…)."


def template_types() -> tuple[str, ...]:
    """Template type names (empty when the template library is unavailable)."""
    try:
        from nsm_core.templates import TEMPLATE_TYPES
    except ImportError:
        return ()
    return tuple(TEMPLATE_TYPES)


class SwapDock(QDockWidget):
    """One row per basic panel group: its title and a variant combo (or none). Choices a
    swap cannot produce for the current garment are greyed, the reason in their tooltip.

    Signal swap_requested(group, variant) with variant '' for "remove the group".
    """

    swap_requested = Signal(str, str)

    def __init__(self, parent=None):
        super().__init__("Swap pieces", parent)
        self.setObjectName("swap_dock")
        self.reg = load_registry()
        body = QWidget(self)
        outer = QVBoxLayout(body)
        self.note = QLabel(SWAP_NOTE)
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

    def refresh(self, present: dict[str, str | None],
                options: dict[str, dict[str, str]] | None = None) -> None:
        """Show each group's current variant: {group: variant or None (present, unknown)};
        groups missing from `present` are absent. `options` ({group: {variant: reason it
        cannot be done, '' when it can}}) greys out what a swap cannot produce."""
        for group, combo in self.combos.items():
            with QSignalBlocker(combo):
                if group not in present:
                    combo.setCurrentIndex(0)
                else:
                    v = present[group] or "__current__"  # present, variant unknown
                    i = combo.findData(v)
                    if i < 0:
                        combo.addItem("(current)" if v == "__current__" else v, v)
                        i = combo.count() - 1
                    combo.setCurrentIndex(i)
            if options is not None:
                self._grey(combo, options.get(group, {}), present.get(group, "__absent__"))

    def _grey(self, combo: QComboBox, reasons: dict[str, str], current) -> None:
        model = combo.model()
        for i in range(combo.count()):
            data = combo.itemData(i)
            item = model.item(i)
            if data in ("__current__", current) or (data == "" and current == "__absent__"):
                why = ""  # what is there now is always shown as itself
            else:
                why = reasons.get(data, "not possible for this garment")
            item.setEnabled(not why)
            item.setToolTip(why or ("Remove this group" if data == "" else f"Use {data}'s"))

    def is_offered(self, group: str, variant: str) -> bool:
        """True when the row's choice `variant` is enabled (tests, tools)."""
        combo = self.combos[group]
        i = combo.findData(variant)
        return i >= 0 and combo.model().item(i).isEnabled()

    def set_available(self, on: bool, reason: str = "") -> None:
        """Enable the rows (they need the NSM model)."""
        for combo in self.combos.values():
            combo.setEnabled(on)
        self.note.setText(SWAP_NOTE if on else reason)

    def _on_activated(self, group: str) -> None:
        data = self.combos[group].currentData()
        if data == "__current__":
            return
        self.swap_requested.emit(group, data or "")


class InterpolationDock(QDockWidget):
    """Blend the current garment with another one: γ = (1 − α)·γ_current + α·γ_other.

    The slider runs from the current garment (α = 0, left) to the other one (α = 1),
    each end labelled with its garment's name. Signals: b_requested(kind, value) with kind
    'file' (a path, '' to browse) or 'template' (a type name); alpha_changed(α);
    apply_requested().
    """

    b_requested = Signal(str, str)
    alpha_changed = Signal(float)
    apply_requested = Signal()

    STEPS = 100

    def __init__(self, parent=None):
        super().__init__("Blend garments", parent)
        self.setObjectName("interp_dock")
        body = QWidget(self)
        lay = QVBoxLayout(body)
        row = QHBoxLayout()
        row.addWidget(QLabel("Blend with:"))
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
        self.b_label = QLabel("No second garment chosen.")
        self.b_label.setWordWrap(True)
        self.b_label.setStyleSheet("color: #555;")
        lay.addWidget(self.b_label)
        srow = QHBoxLayout()
        self.a_end = QLabel("current")
        self.b_end = QLabel("other")
        srow.addWidget(self.a_end)
        self.slider = QSlider(Qt.Orientation.Horizontal)
        self.slider.setObjectName("interp_slider")
        self.slider.setRange(0, self.STEPS)
        self.slider.setValue(0)
        self.slider.setEnabled(False)
        self.slider.valueChanged.connect(self._on_slider)
        srow.addWidget(self.slider, 1)
        srow.addWidget(self.b_end)
        lay.addLayout(srow)
        self.alpha_label = QLabel("")
        lay.addWidget(self.alpha_label)
        self.apply_button = QPushButton("Use this blend as the pattern")
        self.apply_button.setEnabled(False)
        self.apply_button.clicked.connect(self.apply_requested)
        lay.addWidget(self.apply_button)
        lay.addStretch(1)
        self.setWidget(body)
        self._names = ("current", "other")
        self._label()

    @property
    def alpha(self) -> float:
        """α in [0, 1] (0: the current garment, 1: the other one)."""
        return self.slider.value() / self.STEPS

    def set_alpha(self, alpha: float) -> None:
        """Move the slider (emits alpha_changed)."""
        self.slider.setValue(int(round(alpha * self.STEPS)))

    def set_names(self, current: str, other: str) -> None:
        """Label the slider's ends with the two garments' names."""
        self._names = (current, other)
        self.a_end.setText(current)
        self.b_end.setText(other)
        self._label()

    def set_b(self, name: str | None, ready: bool) -> None:
        """Show which garment is chosen; `ready` enables the slider (both are read)."""
        self.b_label.setText(f"Blending with {name}" if name else "No second garment chosen.")
        self.slider.setEnabled(ready)
        self.apply_button.setEnabled(ready and self.alpha > 0.0)

    def reset(self) -> None:
        """Back to α = 0 (the current garment) without emitting."""
        with QSignalBlocker(self.slider):
            self.slider.setValue(0)
        self._label()
        self.apply_button.setEnabled(False)

    def set_available(self, on: bool, reason: str = "") -> None:
        """Enable the dock (it needs the garment model)."""
        self.source.setEnabled(on)
        if on and not self.slider.isEnabled():
            self.b_label.setText("No second garment chosen.")
        if not on:
            self.slider.setEnabled(False)
            self.apply_button.setEnabled(False)
            self.b_label.setText(reason)

    def _label(self) -> None:
        a = self.alpha
        cur, other = self._names
        what = cur if a == 0 else other if a == 1 else f"{1 - a:.0%} {cur}, {a:.0%} {other}"
        self.alpha_label.setText(f"Showing: {what}")

    def _on_slider(self, _value: int) -> None:
        self._label()
        self.apply_button.setEnabled(self.slider.isEnabled() and self.alpha > 0.0)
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
