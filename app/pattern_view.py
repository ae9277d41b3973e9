"""The 2D pattern editor: panels at true scale on a cm grid, with draggable handles.

Scene units are cm. Pattern y points up, Qt's y down, so a panel-local point (x, y) is
drawn at (x + ox, −(y + oy)) with (ox, oy) the panel's flat-lay offset. The view keeps
its items across geometry edits (it moves them in place, so a handle being dragged
survives) and rebuilds them only when the pattern's structure changes.
"""

from __future__ import annotations

from itertools import count

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QPainter, QPainterPath, QPen
from PySide6.QtWidgets import QGraphicsPathItem, QGraphicsScene, QGraphicsView

from nsm_core.colors import panel_color
from nsm_core.pattern.edit import HandleKey, move_handle
from nsm_core.pattern.geometry import sample_edge
from nsm_core.pattern.model import EdgeRef, SewingPattern

from .document import Document, structure_key
from .pattern_items import (
    GREY,
    Drag,
    EdgeItem,
    HandleItem,
    PanelItem,
    PanelItems,
    TagItem,
    add_panel_items,
    best_layout,
    configure_view,
    cosmetic_pen,
    draw_grid,
    draw_scale_bar,
    edge_text,
    pick_item,
    polygon_path,
    preview_items,
    qcolor,
    start_drag,
    warned_pen,
)
from .qtpost import Coalesce

MIN_SCALE, MAX_SCALE = 0.4, 200.0  # pixels per cm
DRAG_EDIT_MS = 33  # a drag's edits at most ~30 a second (the 2D follows at that rate)


class PatternView(QGraphicsView):
    """Panels of the document laid flat; drag handles to edit (through the document).

    Signals: panel_selected(name or ''), hover_info(text) for the status bar,
    notice(text) for what the user should know (a mirror that cannot be applied).
    """

    panel_selected = Signal(str)
    hover_info = Signal(str)
    notice = Signal(str)

    def __init__(self, doc: Document, parent=None):
        super().__init__(parent)
        self.doc = doc
        self.setScene(QGraphicsScene(self))
        configure_view(self)
        self.symmetric = False
        self._show_ghost = True
        self._offsets: dict[str, np.ndarray] = {}
        self._parts: dict[str, PanelItems] = {}
        self._panels: dict[str, PanelItem] = {}
        self._edges: dict[str, list[EdgeItem]] = {}
        self._handles: dict[HandleKey, HandleItem] = {}
        self._name_tags: dict[str, TagItem] = {}
        self._ghosts: dict[str, QGraphicsPathItem] = {}
        self._ghost_data: dict[str, np.ndarray] = {}
        self._preview: list[QGraphicsPathItem] = []
        self._length_tag: TagItem | None = None
        self._hover_edge: EdgeRef | None = None
        self._selected_edge: EdgeRef | None = None
        self._selected_panel = ""
        self._drag: Drag | None = None
        self._pan_from: QPointF | None = None
        self._space = False
        self._serial = count(1)
        self._structure = None
        # A drag applies the newest mouse position at most every DRAG_EDIT_MS, on its own
        # event-loop turn (see qtpost.Coalesce); the release position always.
        self._moves = Coalesce(self.drag_to, self, DRAG_EDIT_MS)
        self._warned: set[EdgeRef] = set()
        self.doc.pattern_changed.connect(self._on_pattern_changed)
        self._rebuild()
        self.scale(4.0, 4.0)

    # --- public -------------------------------------------------------------------------
    @property
    def offsets(self) -> dict[str, np.ndarray]:
        """Flat-lay offset (2,) cm of each panel."""
        return self._offsets

    def scene_point(self, panel: str, local: np.ndarray) -> QPointF:
        """Scene position of a panel-local point (2,) cm."""
        off = self._offsets[panel]
        return QPointF(float(local[0] + off[0]), float(-(local[1] + off[1])))

    def local_point(self, panel: str, scene: QPointF) -> np.ndarray:
        """Panel-local point (2,) cm of a scene position."""
        off = self._offsets[panel]
        return np.array([scene.x() - off[0], -scene.y() - off[1]])

    def handle_item(self, key: HandleKey) -> HandleItem:
        """The item of a handle (for tests and tools)."""
        return self._handles[key]

    def selected_panel(self) -> str:
        """Name of the selected panel ('' when none)."""
        return self._selected_panel

    def select_panel(self, name: str) -> None:
        """Select a panel (highlighted outline, info signal)."""
        if name == self._selected_panel:
            return
        self._selected_panel = name
        self._restyle()
        self.panel_selected.emit(name)

    def select_edge(self, panel: str, edge: int) -> None:
        """Select one edge (and its panel), e.g. a seam picked in the seam check."""
        if panel not in self._panels:
            return
        self._select(EdgeRef(panel, edge), panel)
        self.centerOn(self._edges[panel][edge].sceneBoundingRect().center())

    def _select(self, edge: EdgeRef | None, panel: str) -> None:
        self._selected_edge = edge
        self.select_panel(panel)
        self._restyle()
        self._update_length_tag()

    def set_seam_warnings(self, refs: set[EdgeRef]) -> None:
        """Mark the edges of mismatched seams (drawn dashed red over their colour)."""
        self._warned = set(refs)
        self._restyle()

    def relayout(self) -> None:
        """Lay the panels out flat again (after edits made them overlap)."""
        self._offsets = {}
        self._rebuild()
        self.fit()

    def fit(self) -> None:
        """Zoom to show every panel."""
        rect = QRectF()
        for item in self._panels.values():
            rect = rect.united(item.sceneBoundingRect())
        if rect.isEmpty():
            return
        self.fitInView(rect.adjusted(-8, -8, 8, 8), Qt.AspectRatioMode.KeepAspectRatio)

    def set_show_ghost(self, on: bool) -> None:
        """Show or hide the PCA ghost outlines."""
        self._show_ghost = bool(on)
        for g in self._ghosts.values():
            g.setVisible(self._show_ghost)

    def set_ghost(self, outlines: dict[str, np.ndarray]) -> None:
        """PCA reconstruction of each panel (panel-local (K, 2) cm), drawn faint."""
        self._ghost_data = dict(outlines)
        self._sync_ghosts()

    def set_preview(self, pattern: SewingPattern | None) -> None:
        """Dashed outlines of a pattern to preview (the blend), or None to clear."""
        for item in self._preview:
            self.scene().removeItem(item)
        self._preview = [] if pattern is None else preview_items(self.scene(), pattern,
                                                                 self._offsets)

    # --- building / syncing ------------------------------------------------------------
    def _on_pattern_changed(self, structural: bool) -> None:
        if structural or self._structure_changed():
            self._drag = None
            self._rebuild()
        else:
            self._sync()

    def _structure_changed(self) -> bool:
        return structure_key(self.doc.pattern) != self._structure

    def _rebuild(self) -> None:
        """Drop every item and build them for the current pattern."""
        pattern = self.doc.pattern
        self._structure = structure_key(pattern)
        scene = self.scene()
        for item in list(scene.items()):
            if item.parentItem() is None:
                scene.removeItem(item)
        self._panels, self._edges, self._handles, self._parts = {}, {}, {}, {}
        self._name_tags, self._ghosts, self._preview = {}, {}, []
        self._hover_edge = None
        if self._selected_edge is not None and self._selected_edge.panel not in pattern.panels:
            self._selected_edge = None
        if self._selected_panel and self._selected_panel not in pattern.panels:
            self._selected_panel = ""
            self.panel_selected.emit("")
        if set(self._offsets) != set(pattern.panels):
            self._offsets = best_layout(pattern, self.viewport().width(),
                                        self.viewport().height())
        stitch_of = {}
        for k, s in enumerate(pattern.stitches):
            for side in s.sides():
                stitch_of[side] = k
        unsupported = set(self.doc.unsupported)
        for pi, (name, panel) in enumerate(pattern.panels.items()):
            color = GREY if name in unsupported else panel_color(pi)
            parts = add_panel_items(scene, name, panel, color, stitch_of,
                                    name in unsupported, self._show_ghost)
            self._parts[name] = parts
            self._panels[name], self._edges[name] = parts.panel, parts.edges
            self._handles.update(parts.handles)
            self._name_tags[name], self._ghosts[name] = parts.name_tag, parts.ghost
        self._length_tag = TagItem("", fg="#ffffff", bg="#303030", bg_alpha=225, bold=True)
        self._length_tag.setZValue(20)
        self._length_tag.setVisible(False)
        scene.addItem(self._length_tag)
        self._ghost_data = {k: v for k, v in self._ghost_data.items() if k in pattern.panels}
        self._sync()
        self._sync_ghosts()
        self._restyle()
        rect = scene.itemsBoundingRect()
        scene.setSceneRect(rect.adjusted(-3000, -3000, 3000, 3000))

    def _sync(self) -> None:
        """Move every item to the current geometry (structure unchanged)."""
        # Only geometry moved: ghosts (offsets) and highlights stay (set on a rebuild).
        for name, panel in self.doc.pattern.panels.items():
            self._parts[name].sync(panel, self._offsets[name])
        self._update_length_tag()

    def _sync_ghosts(self) -> None:
        for name, item in self._ghosts.items():
            pts = self._ghost_data.get(name)
            item.setPath(polygon_path(pts, self._offsets[name]) if pts is not None
                         else QPainterPath())

    def _restyle(self) -> None:
        """Selection and hover highlights."""
        for name, item in self._panels.items():
            sel = name == self._selected_panel
            # A wide halo under the edge strokes, and a stronger fill.
            halo = cosmetic_pen(qcolor("#1e88e5", 150), 9.0)
            item.setPen(halo if sel else QPen(Qt.PenStyle.NoPen))
            fill = QColor(item.base_fill)
            fill.setAlpha(150 if sel else item.base_fill.alpha())
            item.setBrush(QBrush(fill))
        for edges in self._edges.values():
            for e in edges:
                if e.ref == self._hover_edge or e.ref == self._selected_edge:
                    pen = QPen(e.base_pen)
                    pen.setWidthF(e.base_pen.widthF() + 2.5)
                    pen.setColor(QColor("#ff9800") if e.ref == self._selected_edge
                                 else e.base_pen.color().lighter(115))
                    e.setPen(pen)
                elif e.ref in self._warned:
                    e.setPen(warned_pen(e.base_pen))
                else:
                    e.setPen(e.base_pen)

    def _update_length_tag(self) -> None:
        ref = self._hover_edge or self._selected_edge
        tag = self._length_tag
        if tag is None:
            return
        pattern = self.doc.pattern
        if ref is None or ref.panel not in pattern.panels:
            tag.setVisible(False)
            return
        tag.set_text(edge_text(pattern, ref))
        panel = pattern.panels[ref.panel]
        mid = sample_edge(panel, panel.edges[ref.edge], 5)[2]
        lift = -18 / max(self.transform().m11(), 1e-6)  # 18 px above the edge
        tag.setPos(self.scene_point(ref.panel, mid) + QPointF(0, lift))
        tag.setVisible(True)

    # --- mouse / keys ------------------------------------------------------------------------
    def mousePressEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Start a handle drag, a pan, or select a panel/edge."""
        button = event.button()
        if button in (Qt.MouseButton.MiddleButton, Qt.MouseButton.RightButton) or (
                button == Qt.MouseButton.LeftButton and self._space):
            self._pan_from = event.position()
            self.setCursor(Qt.CursorShape.ClosedHandCursor)
            return
        if button != Qt.MouseButton.LeftButton:
            super().mousePressEvent(event)
            return
        item = pick_item(self, event.position())
        if isinstance(item, HandleItem):
            self.begin_drag(item.key)
            self.select_panel(item.key.panel)
        elif isinstance(item, EdgeItem):
            self._select(item.ref, item.ref.panel)
        else:
            self._select(None, item.name if isinstance(item, PanelItem) else "")

    def mouseMoveEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Drag a handle, pan, or update the hovered edge."""
        if self._pan_from is not None:
            d = event.position() - self._pan_from
            self._pan_from = event.position()
            self.horizontalScrollBar().setValue(self.horizontalScrollBar().value() - int(d.x()))
            self.verticalScrollBar().setValue(self.verticalScrollBar().value() - int(d.y()))
            return
        if self._drag is not None:
            self._moves.offer(self.mapToScene(event.position().toPoint()))
            return
        item = pick_item(self, event.position())
        ref = item.ref if isinstance(item, EdgeItem) else None
        if ref != self._hover_edge:
            self._hover_edge = ref
            self._restyle()
            self._update_length_tag()
            if ref is not None:
                self.hover_info.emit(self._length_tag.text() if self._length_tag else "")
        super().mouseMoveEvent(event)

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """End a drag or a pan."""
        if self._pan_from is not None:
            self._pan_from = None
            self.unsetCursor()
            return
        if self._drag is not None:
            self._moves.flush()  # the last position is always applied
            self._drag = None
            return
        super().mouseReleaseEvent(event)

    def wheelEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Zoom about the cursor."""
        factor = 1.0015 ** event.angleDelta().y()
        s = self.transform().m11()
        factor = min(max(factor, MIN_SCALE / s), MAX_SCALE / s)
        self.scale(factor, factor)
        self.resetCachedContent()  # the grid spacing depends on the zoom
        self._update_length_tag()

    def keyPressEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Space held: left-drag pans; Escape clears the selection."""
        if event.key() == Qt.Key.Key_Space and not event.isAutoRepeat():
            self._space = True
            self.setCursor(Qt.CursorShape.OpenHandCursor)
            return
        if event.key() == Qt.Key.Key_Escape:
            self._select(None, "")
            return
        super().keyPressEvent(event)

    def keyReleaseEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Space released: back to editing."""
        if event.key() == Qt.Key.Key_Space and not event.isAutoRepeat():
            self._space = False
            self.unsetCursor()
            return
        super().keyReleaseEvent(event)

    # --- dragging (also the programmatic entry point for tests) ---------------------------
    def begin_drag(self, key: HandleKey) -> None:
        """Start dragging a handle (as a mouse press on it does)."""
        self._drag = start_drag(self.doc, key, self.symmetric, next(self._serial),
                                self.notice.emit)

    def drag_to(self, scene_pos: QPointF) -> bool:
        """Move the dragged handle to a scene position; False when the edit was refused."""
        d = self._drag
        if d is None:
            return False
        local = self.local_point(d.key.panel, scene_pos)
        candidate = move_handle(d.start, d.key, local, d.mirror)
        what = "control point" if d.key.is_control else "vertex"
        return self.doc.edit(candidate, f"Move {d.key.panel} {what} {d.key.index}",
                             merge_key=("drag", d.serial))

    def end_drag(self) -> None:
        """Finish the drag (as a mouse release does)."""
        self._moves.discard()
        self._drag = None

    # --- painting -----------------------------------------------------------------------------
    def drawBackground(self, painter: QPainter, rect: QRectF) -> None:  # noqa: N802
        """Paper and the cm grid."""
        draw_grid(painter, rect, self.transform().m11())

    def drawForeground(self, painter: QPainter, rect: QRectF) -> None:  # noqa: N802
        """The scale bar."""
        draw_scale_bar(painter, self.transform().m11(), self.viewport().height())

    def close_view(self) -> None:
        """Disconnect from the document (napari style: views unsubscribe on close)."""
        self.doc.pattern_changed.disconnect(self._on_pattern_changed)  # no error if gone
