"""The seam check and measurements dock: every stitch's two lengths (mismatches in red,
and marked on the pattern), and the garment's measurements, updated with the mesh."""

from __future__ import annotations

from PySide6.QtCore import Qt, QTimer, Signal
from PySide6.QtGui import QBrush, QColor
from PySide6.QtWidgets import (
    QDockWidget,
    QLabel,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from nsm_core.measurements import garment_measurements
from nsm_core.pattern.model import EdgeRef, SewingPattern
from nsm_core.readout import ReadoutMesh
from nsm_core.swap import SEAM_TOLERANCE, SeamLength, seam_lengths

MEASURE_EVERY_MS = 150  # during a drag, measure the newest mesh at most this often
MISMATCH = QColor("#fde0dc")


def _table(headers: list[str]) -> QTableWidget:
    t = QTableWidget(0, len(headers))
    t.setHorizontalHeaderLabels(headers)
    t.verticalHeader().setVisible(False)
    t.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)
    t.setSelectionBehavior(QTableWidget.SelectionBehavior.SelectRows)
    t.horizontalHeader().setStretchLastSection(True)
    return t


# What the measurements were taken on, by the shown mesh's kind (`MeshJobResult.kind`).
MEASURED = {"drape": "physics drape", "physics": "physics drape", "rest": "flat layout",
            "interp": "blend preview", "quality": "quality mesh"}


class MeasureDock(QDockWidget):
    """Seams and measurements. Signals: seam_selected(panel, edge) when a seam row is
    clicked, mismatches(set of EdgeRef) after each seam check (for the pattern view)."""

    seam_selected = Signal(str, int)
    mismatches = Signal(object)

    def __init__(self, parent=None):
        super().__init__("Seams and measurements", parent)
        self.setObjectName("measure_dock")
        body = QWidget(self)
        lay = QVBoxLayout(body)
        self.seam_note = QLabel("")
        self.seam_note.setWordWrap(True)
        lay.addWidget(self.seam_note)
        self.seams = _table(["#", "Piece A", "Piece B", "A cm", "B cm", "A − B"])
        self.seams.cellClicked.connect(self._on_seam_clicked)
        lay.addWidget(self.seams, 3)
        self.measure_note = QLabel("Garment measurements")
        lay.addWidget(self.measure_note)
        self.measures = _table(["Measurement", "cm", "Ease"])
        lay.addWidget(self.measures, 2)
        self.setWidget(body)
        self._rows: list[SeamLength] = []
        self._pending: tuple[ReadoutMesh, str, dict[str, str] | None] | None = None
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(MEASURE_EVERY_MS)
        self._timer.timeout.connect(self._measure)
        self._pattern: SewingPattern | None = None
        self._seam_timer = QTimer(self)
        self._seam_timer.setSingleShot(True)
        self._seam_timer.setInterval(MEASURE_EVERY_MS)
        self._seam_timer.timeout.connect(self.check_now)

    # --- seams ---------------------------------------------------------------------------
    def set_pattern(self, pattern: SewingPattern) -> None:
        """Check every stitch of `pattern` (at most every MEASURE_EVERY_MS during a drag)."""
        self._pattern = pattern
        if not self._seam_timer.isActive():
            self._seam_timer.start()

    def check_now(self) -> None:
        """Run the pending seam check at once."""
        self._seam_timer.stop()
        if self._pattern is not None:
            self._check(self._pattern)

    def _check(self, pattern: SewingPattern) -> None:
        self._rows = seam_lengths(pattern)
        t = self.seams
        t.setRowCount(len(self._rows))
        bad: set[EdgeRef] = set()
        for r, s in enumerate(self._rows):
            cells = [str(s.index + 1), f"{s.a[0]} {s.a[1]}", f"{s.b[0]} {s.b[1]}",
                     f"{s.length_a:.1f}", f"{s.length_b:.1f}",
                     f"{round(s.difference, 1) + 0.0:+.1f}"]  # + 0.0: no "-0.0"
            off = s.relative > SEAM_TOLERANCE
            if off:
                bad |= {EdgeRef(*s.a), EdgeRef(*s.b)}
            for c, text in enumerate(cells):
                item = QTableWidgetItem(text)
                if c >= 3:
                    item.setTextAlignment(Qt.AlignmentFlag.AlignRight
                                          | Qt.AlignmentFlag.AlignVCenter)
                if off:
                    item.setBackground(QBrush(MISMATCH))
                    item.setToolTip(f"The two sides differ by {s.relative:.0%}: the longer "
                                    "one will pucker or be eased in")
                t.setItem(r, c, item)
        n = len(bad) // 2
        t.resizeColumnsToContents()
        self.seam_note.setText(f"{len(self._rows)} seams · " + (
            f"<b style='color:#c62828'>{n} do not match</b> (> {SEAM_TOLERANCE:.0%})" if n
            else "all match"))
        self.mismatches.emit(bad)

    def mismatched(self) -> list[SeamLength]:
        """The seams whose sides differ by more than the tolerance."""
        return [s for s in self._rows if s.relative > SEAM_TOLERANCE]

    def select_panel(self, name: str) -> None:
        """Highlight the seams of a panel (the pattern's or the 3D view's selection)."""
        self.seams.clearSelection()
        for r, s in enumerate(self._rows):
            if name and name in (s.a[0], s.b[0]):
                self.seams.selectRow(r)
                break

    def _on_seam_clicked(self, row: int, _col: int) -> None:
        if 0 <= row < len(self._rows):
            self.seam_selected.emit(*self._rows[row].a)

    # --- measurements --------------------------------------------------------------------
    def set_mesh(self, readout: ReadoutMesh, kind: str,
                 panel_groups: dict[str, str] | None = None) -> None:
        """Measure the mesh on screen (at most every MEASURE_EVERY_MS during a drag);
        `panel_groups` {panel: basic panel group} from the document."""
        self._pending = (readout, kind, panel_groups)
        if not self._timer.isActive():
            self._timer.start()

    def _measure(self) -> None:
        if self._pending is None:
            return
        readout, kind, groups = self._pending
        self._pending = None
        rows = garment_measurements(readout, panel_groups=groups)
        t = self.measures
        t.setRowCount(len(rows))
        for r, m in enumerate(rows):
            ease = "" if m.ease is None else f"{m.ease:+.1f}"
            for c, text in enumerate((m.name, f"{m.value:.1f}", ease)):
                item = QTableWidgetItem(text)
                if c:
                    item.setTextAlignment(Qt.AlignmentFlag.AlignRight
                                          | Qt.AlignmentFlag.AlignVCenter)
                t.setItem(r, c, item)
        t.resizeColumnsToContents()
        source = MEASURED.get(kind, "live preview")
        self.measure_note.setText(f"Garment measurements (of the {source})")

    def measurement(self, name: str) -> float | None:
        """The value shown for a measurement (tests, tools)."""
        for r in range(self.measures.rowCount()):
            if self.measures.item(r, 0).text() == name:
                return float(self.measures.item(r, 1).text())
        return None
