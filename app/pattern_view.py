"""The 2D pattern editor: panels at true scale on a cm grid, with draggable handles.

Scene units are cm. Pattern y points up, Qt's y down, so a panel-local point (x, y) is
drawn at (x + ox, −(y + oy)) with (ox, oy) the panel's flat-lay offset. The view keeps
its items across geometry edits (it moves them in place, so a handle being dragged
survives) and rebuilds them only when the pattern's structure changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import count

import numpy as np
from PySide6.QtCore import QPoint, QPointF, QRect, QRectF, Qt, Signal
from PySide6.QtGui import (
    QBrush,
    QColor,
    QFont,
    QFontMetricsF,
    QPainter,
    QPainterPath,
    QPen,
    QPolygonF,
)
from PySide6.QtWidgets import (
    QGraphicsItem,
    QGraphicsPathItem,
    QGraphicsRectItem,
    QGraphicsScene,
    QGraphicsView,
)

from nsm_core.colors import panel_color, stitch_color
from nsm_core.panels import load_registry
from nsm_core.pattern.edit import HandleKey, mirror_partner, move_handle, vertex_correspondence
from nsm_core.pattern.geometry import control_points, edge_length, sample_edge
from nsm_core.pattern.model import EdgeRef, Panel, SewingPattern
from nsm_core.pattern.svg import layout_panels

from .document import Document

HANDLE_PX = 8.0
PICK_PX = 6  # pick tolerance around the cursor, pixels
GREY = "#b4b4b4"
MIN_SCALE, MAX_SCALE = 0.4, 200.0  # pixels per cm


def _qcolor(hex_color: str, alpha: int = 255) -> QColor:
    c = QColor(hex_color)
    c.setAlpha(alpha)
    return c


def _pen(color: QColor | str, width: float = 1.5, style=Qt.PenStyle.SolidLine) -> QPen:
    pen = QPen(QColor(color) if isinstance(color, str) else color, width)
    pen.setCosmetic(True)  # width in pixels, whatever the zoom
    pen.setStyle(style)
    pen.setCapStyle(Qt.PenCapStyle.RoundCap)
    pen.setJoinStyle(Qt.PenJoinStyle.RoundJoin)
    return pen


class TagItem(QGraphicsItem):
    """A small label with a rounded background, constant size on screen."""

    def __init__(self, text: str = "", fg: str = "#202020", bg: str = "#ffffff",
                 bg_alpha: int = 220, bold: bool = False, parent=None):
        super().__init__(parent)
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIgnoresTransformations)
        self.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
        self._font = QFont()
        self._font.setPointSizeF(8.5)
        self._font.setBold(bold)
        self._fg, self._bg = QColor(fg), _qcolor(bg, bg_alpha)
        self._text = ""
        self._rect = QRectF()
        self.set_text(text)

    def set_text(self, text: str) -> None:
        """Change the label."""
        if text == self._text:
            return
        self.prepareGeometryChange()
        self._text = text
        w = QFontMetricsF(self._font).horizontalAdvance(text) + 8
        h = QFontMetricsF(self._font).height() + 2
        self._rect = QRectF(-w / 2, -h / 2, w, h)

    def text(self) -> str:
        """The label."""
        return self._text

    def boundingRect(self) -> QRectF:  # noqa: N802 - Qt's name
        """Item-local bounds (pixels)."""
        return self._rect

    def paint(self, painter: QPainter, option, widget=None) -> None:
        """Rounded box + text."""
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.setPen(Qt.PenStyle.NoPen)
        painter.setBrush(self._bg)
        painter.drawRoundedRect(self._rect, 4, 4)
        painter.setPen(self._fg)
        painter.setFont(self._font)
        painter.drawText(self._rect, Qt.AlignmentFlag.AlignCenter, self._text)


class HandleItem(QGraphicsRectItem):
    """A draggable vertex (square) or curve control point (circle); fixed pixel size."""

    def __init__(self, key: HandleKey, color: str):
        s = HANDLE_PX if not key.is_control else HANDLE_PX - 1
        super().__init__(-s / 2, -s / 2, s, s)
        self.key = key
        self.setFlag(QGraphicsItem.GraphicsItemFlag.ItemIgnoresTransformations)
        self.setAcceptHoverEvents(True)
        self.setCursor(Qt.CursorShape.SizeAllCursor)
        self._fill = QColor("#ffffff") if not key.is_control else _qcolor(color)
        self.setBrush(self._fill)
        self.setPen(_pen("#303030", 1.2))
        self.setZValue(10)

    def paint(self, painter: QPainter, option, widget=None) -> None:
        """Square for vertices, circle for control points."""
        painter.setRenderHint(QPainter.RenderHint.Antialiasing)
        painter.setPen(self.pen())
        painter.setBrush(self.brush())
        if self.key.is_control:
            painter.drawEllipse(self.rect())
        else:
            painter.drawRect(self.rect())

    def hoverEnterEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Highlight under the cursor."""
        self.setBrush(QColor("#ffd54f"))
        super().hoverEnterEvent(event)

    def hoverLeaveEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Back to normal."""
        self.setBrush(self._fill)
        super().hoverLeaveEvent(event)


class EdgeItem(QGraphicsPathItem):
    """One panel edge (its outline stroke); hover/selection show its length."""

    def __init__(self, ref: EdgeRef, pen: QPen):
        super().__init__()
        self.ref = ref
        self.base_pen = pen
        self.setPen(pen)
        self.setZValue(3)


class PanelItem(QGraphicsPathItem):
    """A panel's filled outline."""

    def __init__(self, name: str, fill: QColor):
        super().__init__()
        self.name = name
        self.base_fill = QColor(fill)
        self.setBrush(QBrush(fill))
        self.setPen(Qt.PenStyle.NoPen)
        self.setZValue(0)


@dataclass
class _Drag:
    """A handle drag in progress: the pattern it started from and the mirror to apply."""

    key: HandleKey
    start: SewingPattern
    mirror: tuple[str, np.ndarray] | None
    serial: int


def edge_path(panel: Panel, i: int, off: np.ndarray, move: bool = True,
              path: QPainterPath | None = None) -> QPainterPath:
    """QPainterPath of edge i in scene coordinates (exact Béziers, sampled circle arcs)."""
    e = panel.edges[i]
    path = path if path is not None else QPainterPath()

    def q(p) -> QPointF:
        return QPointF(float(p[0] + off[0]), float(-(p[1] + off[1])))

    p0, p1 = panel.vertices[e.start], panel.vertices[e.end]
    if move:
        path.moveTo(q(p0))
    if e.kind == "quadratic":
        (c,) = control_points(panel, e)
        path.quadTo(q(c), q(p1))
    elif e.kind == "cubic":
        c1, c2 = control_points(panel, e)
        path.cubicTo(q(c1), q(c2), q(p1))
    elif e.kind == "circle":
        for p in sample_edge(panel, e, 33)[1:]:
            path.lineTo(q(p))
    else:
        path.lineTo(q(p1))
    return path


def panel_path(panel: Panel, off: np.ndarray) -> QPainterPath:
    """Closed filled outline of a panel in scene coordinates."""
    path = QPainterPath()
    for i in range(len(panel.edges)):
        edge_path(panel, i, off, move=(i == 0), path=path)
    path.closeSubpath()
    return path


def polygon_path(points: np.ndarray, off: np.ndarray) -> QPainterPath:
    """Closed polygon (K, 2) panel-local cm → scene path."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    path = QPainterPath()
    if len(pts):
        path.addPolygon(QPolygonF([QPointF(x + off[0], -(y + off[1])) for x, y in pts]))
        path.closeSubpath()
    return path


class PatternView(QGraphicsView):
    """Panels of the document laid flat; drag handles to edit (through the document).

    Signals: panel_selected(name or ''), hover_info(text) for the status bar.
    """

    panel_selected = Signal(str)
    hover_info = Signal(str)

    def __init__(self, doc: Document, parent=None):
        super().__init__(parent)
        self.doc = doc
        self.setScene(QGraphicsScene(self))
        self.setRenderHints(QPainter.RenderHint.Antialiasing
                            | QPainter.RenderHint.TextAntialiasing)
        self.setViewportUpdateMode(QGraphicsView.ViewportUpdateMode.FullViewportUpdate)
        self.setCacheMode(QGraphicsView.CacheModeFlag.CacheBackground)  # the grid
        self.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
        self.setResizeAnchor(QGraphicsView.ViewportAnchor.AnchorViewCenter)
        self.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.setMouseTracking(True)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.symmetric = False
        self._show_ghost = True
        self._offsets: dict[str, np.ndarray] = {}
        self._panels: dict[str, PanelItem] = {}
        self._edges: dict[str, list[EdgeItem]] = {}
        self._handles: dict[HandleKey, HandleItem] = {}
        self._ctrl_lines: dict[tuple[str, int], QGraphicsPathItem] = {}
        self._stitch_tags: dict[EdgeRef, TagItem] = {}
        self._name_tags: dict[str, TagItem] = {}
        self._ghosts: dict[str, QGraphicsPathItem] = {}
        self._ghost_data: dict[str, np.ndarray] = {}
        self._preview: list[QGraphicsPathItem] = []
        self._length_tag: TagItem | None = None
        self._hover_edge: EdgeRef | None = None
        self._selected_edge: EdgeRef | None = None
        self._selected_panel = ""
        self._drag: _Drag | None = None
        self._pan_from: QPointF | None = None
        self._space = False
        self._serial = count(1)
        self._structure = None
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
        """Dashed outlines of a pattern to preview (the interpolation), or None to clear."""
        for item in self._preview:
            self.scene().removeItem(item)
        self._preview = []
        if pattern is None:
            return
        for name, panel in pattern.panels.items():
            if name not in self._offsets:
                continue
            item = QGraphicsPathItem(panel_path(panel, self._offsets[name]))
            item.setPen(_pen("#1b1b1b", 1.6, Qt.PenStyle.DashLine))
            item.setZValue(8)
            item.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
            self.scene().addItem(item)
            self._preview.append(item)

    def _layout(self, pattern: SewingPattern) -> dict[str, np.ndarray]:
        """Flat-lay offsets whose rows best fill this view's shape (largest fit scale)."""
        vw, vh = max(self.viewport().width(), 400), max(self.viewport().height(), 400)
        best, best_scale = None, -1.0
        for row_width in (60, 90, 120, 160, 200, 260, 340, 450, 600):
            offsets = layout_panels(pattern, row_width=row_width)
            lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
            for name, p in pattern.panels.items():
                pts = p.vertices + offsets[name]
                lo, hi = np.minimum(lo, pts.min(0)), np.maximum(hi, pts.max(0))
            w, h = np.maximum(hi - lo, 1e-6)
            scale = min(vw / w, vh / h)
            if scale > best_scale * 1.02:  # prefer the earlier (narrower) on near ties
                best, best_scale = offsets, scale
        return best

    # --- building / syncing ------------------------------------------------------------
    def _on_pattern_changed(self, structural: bool) -> None:
        if structural or self._structure_changed():
            self._drag = None
            self._rebuild()
        else:
            self._sync()

    def _structure_changed(self) -> bool:
        from .document import structure_key

        return structure_key(self.doc.pattern) != self._structure

    def _rebuild(self) -> None:
        """Drop every item and build them for the current pattern."""
        from .document import structure_key

        pattern = self.doc.pattern
        self._structure = structure_key(pattern)
        scene = self.scene()
        for item in list(scene.items()):
            if item.parentItem() is None:
                scene.removeItem(item)
        self._panels, self._edges, self._handles = {}, {}, {}
        self._ctrl_lines, self._stitch_tags, self._name_tags = {}, {}, {}
        self._ghosts, self._preview = {}, []
        self._hover_edge = None
        if self._selected_edge is not None and self._selected_edge.panel not in pattern.panels:
            self._selected_edge = None
        if self._selected_panel and self._selected_panel not in pattern.panels:
            self._selected_panel = ""
            self.panel_selected.emit("")
        if set(self._offsets) != set(pattern.panels):
            self._offsets = self._layout(pattern)
        stitch_of = {}
        for k, s in enumerate(pattern.stitches):
            for side in s.sides():
                stitch_of[side] = k
        unsupported = set(self.doc.unsupported)
        for pi, (name, panel) in enumerate(pattern.panels.items()):
            color = GREY if name in unsupported else panel_color(pi)
            item = PanelItem(name, _qcolor(color, 80))
            scene.addItem(item)
            self._panels[name] = item
            edges = []
            for i, _ in enumerate(panel.edges):
                ref = EdgeRef(name, i)
                k = stitch_of.get(ref)
                if k is None:
                    pen = _pen(QColor(color).darker(160), 1.6)
                else:
                    pen = _pen(stitch_color(k), 3.0)
                    tag = TagItem(str(k + 1), fg="#ffffff", bg=stitch_color(k), bg_alpha=255,
                                  bold=True)
                    tag.setZValue(6)
                    scene.addItem(tag)
                    self._stitch_tags[ref] = tag
                e = EdgeItem(ref, pen)
                scene.addItem(e)
                edges.append(e)
            self._edges[name] = edges
            for i in range(len(panel.vertices)):
                key = HandleKey(name, i)
                h = HandleItem(key, color)
                scene.addItem(h)
                self._handles[key] = h
            for j, e in enumerate(panel.edges):
                n_ctrl = len(control_points(panel, e))
                for c in range(n_ctrl):
                    key = HandleKey(name, c, j)
                    h = HandleItem(key, QColor(color).darker(130).name())
                    scene.addItem(h)
                    self._handles[key] = h
                if n_ctrl:
                    line = QGraphicsPathItem()
                    line.setPen(_pen("#808080", 1.0, Qt.PenStyle.DashLine))
                    line.setZValue(4)
                    line.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
                    scene.addItem(line)
                    self._ctrl_lines[(name, j)] = line
            label = name + (" (not encodable)" if name in unsupported else "")
            tag = TagItem(label, fg="#202020", bg="#ffffff", bg_alpha=170, bold=True)
            tag.setZValue(7)
            scene.addItem(tag)
            self._name_tags[name] = tag
            ghost = QGraphicsPathItem()
            ghost.setPen(_pen(_qcolor("#303030", 110), 1.2, Qt.PenStyle.DotLine))
            ghost.setZValue(2)
            ghost.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
            ghost.setVisible(self._show_ghost)
            scene.addItem(ghost)
            self._ghosts[name] = ghost
        self._length_tag = TagItem("", fg="#ffffff", bg="#303030", bg_alpha=225, bold=True)
        self._length_tag.setZValue(20)
        self._length_tag.setVisible(False)
        scene.addItem(self._length_tag)
        self._ghost_data = {k: v for k, v in self._ghost_data.items() if k in pattern.panels}
        self._sync()
        rect = scene.itemsBoundingRect()
        scene.setSceneRect(rect.adjusted(-3000, -3000, 3000, 3000))

    def _sync(self) -> None:
        """Move every item to the current geometry (structure unchanged)."""
        pattern = self.doc.pattern
        for name, panel in pattern.panels.items():
            off = self._offsets[name]
            self._panels[name].setPath(panel_path(panel, off))
            for i, item in enumerate(self._edges[name]):
                item.setPath(edge_path(panel, i, off))
                tag = self._stitch_tags.get(item.ref)
                if tag is not None:
                    mid = sample_edge(panel, panel.edges[i], 3)[1]
                    tag.setPos(self.scene_point(name, mid))
            for i, v in enumerate(panel.vertices):
                self._handles[HandleKey(name, i)].setPos(self.scene_point(name, v))
            for j, e in enumerate(panel.edges):
                cps = control_points(panel, e)
                if not len(cps):
                    continue
                for c, cp in enumerate(cps):
                    self._handles[HandleKey(name, c, j)].setPos(self.scene_point(name, cp))
                # The control polygon start → controls → end shows how the curve is pulled.
                poly = [panel.vertices[e.start], *cps, panel.vertices[e.end]]
                path = QPainterPath(self.scene_point(name, poly[0]))
                for q in poly[1:]:
                    path.lineTo(self.scene_point(name, q))
                self._ctrl_lines[(name, j)].setPath(path)
            centre = panel.vertices.mean(0)
            self._name_tags[name].setPos(self.scene_point(name, centre))
        self._sync_ghosts()
        self._restyle()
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
            item.setPen(_pen(_qcolor("#1e88e5", 150), 9.0) if sel else QPen(Qt.PenStyle.NoPen))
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
        panel = pattern.panels[ref.panel]
        e = panel.edges[ref.edge]
        length = edge_length(panel, e)
        text = f"{ref.panel} · edge {ref.edge} · {length:.1f} cm"
        partner = pattern.stitch_partner(ref)
        if partner is not None:
            lp = edge_length(pattern.panels[partner.panel], pattern.panels[partner.panel]
                             .edges[partner.edge])
            text += f"  (sewn to {partner.panel} {partner.edge}: {lp:.1f} cm)"
        tag.set_text(text)
        pts = sample_edge(panel, e, 5)
        pos = self.scene_point(ref.panel, pts[2])
        tag.setPos(pos + QPointF(0, -18 / max(self.transform().m11(), 1e-6)))
        tag.setVisible(True)

    # --- picking ---------------------------------------------------------------------------
    def _pick(self, pos) -> QGraphicsItem | None:
        """Topmost handle, else edge, else panel under view position `pos`."""
        rect = QRect(int(pos.x()) - PICK_PX, int(pos.y()) - PICK_PX, 2 * PICK_PX, 2 * PICK_PX)
        items = self.items(rect)
        for kind in (HandleItem, EdgeItem):
            hits = [i for i in items if isinstance(i, kind)]
            if hits:
                return hits[0]
        for i in self.items(QPoint(int(pos.x()), int(pos.y()))):
            if isinstance(i, PanelItem):
                return i
        return None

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
            return super().mousePressEvent(event)
        item = self._pick(event.position())
        if isinstance(item, HandleItem):
            self._start_drag(item.key)
            self.select_panel(item.key.panel)
            return
        if isinstance(item, EdgeItem):
            self._selected_edge = item.ref
            self.select_panel(item.ref.panel)
        elif isinstance(item, PanelItem):
            self._selected_edge = None
            self.select_panel(item.name)
        else:
            self._selected_edge = None
            self.select_panel("")
        self._restyle()
        self._update_length_tag()

    def mouseMoveEvent(self, event) -> None:  # noqa: N802 - Qt's name
        """Drag a handle, pan, or update the hovered edge."""
        if self._pan_from is not None:
            d = event.position() - self._pan_from
            self._pan_from = event.position()
            self.horizontalScrollBar().setValue(self.horizontalScrollBar().value() - int(d.x()))
            self.verticalScrollBar().setValue(self.verticalScrollBar().value() - int(d.y()))
            return
        if self._drag is not None:
            self.drag_to(self.mapToScene(event.position().toPoint()))
            return
        item = self._pick(event.position())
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
            self._selected_edge = None
            self.select_panel("")
            self._restyle()
            self._update_length_tag()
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
    def _start_drag(self, key: HandleKey) -> None:
        pattern = self.doc.pattern
        mirror = None
        if self.symmetric:
            partner = mirror_partner(pattern, self.doc.slots, load_registry(), key.panel) \
                or key.panel  # no partner piece: the panel's own left/right halves
            match = vertex_correspondence(pattern, key.panel, partner)
            if match is not None:
                mirror = (partner, match)
        self._drag = _Drag(key, pattern, mirror, next(self._serial))

    def begin_drag(self, key: HandleKey) -> None:
        """Start dragging a handle (as a mouse press on it does)."""
        self._start_drag(key)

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
        self._drag = None

    # --- painting -----------------------------------------------------------------------------
    def drawBackground(self, painter: QPainter, rect: QRectF) -> None:  # noqa: N802
        """Paper colour and a cm grid (1/5/10 cm minor, 10/50 cm major lines)."""
        painter.setRenderHint(QPainter.RenderHint.Antialiasing, False)  # crisp and cheap
        painter.fillRect(rect, QColor("#fafaf7"))
        px = self.transform().m11()
        minor = next((s for s in (1.0, 5.0, 10.0, 50.0) if s * px >= 7), 100.0)
        major = 10.0 if minor < 10 else 50.0 if minor < 50 else 500.0
        for step, color in ((minor, "#ececec"), (major, "#d2d2d2")):
            painter.setPen(_pen(color, 1.0))
            x0 = np.floor(rect.left() / step) * step
            y0 = np.floor(rect.top() / step) * step
            xs = np.arange(x0, rect.right() + step, step)
            ys = np.arange(y0, rect.bottom() + step, step)
            for x in xs:
                painter.drawLine(QPointF(x, rect.top()), QPointF(x, rect.bottom()))
            for y in ys:
                painter.drawLine(QPointF(rect.left(), y), QPointF(rect.right(), y))

    def drawForeground(self, painter: QPainter, rect: QRectF) -> None:  # noqa: N802
        """A scale bar in the lower-left corner of the view."""
        painter.save()
        painter.resetTransform()
        px = self.transform().m11()
        length_cm = next((s for s in (1, 2, 5, 10, 20, 50, 100) if s * px >= 60), 200)
        w = length_cm * px
        h = self.viewport().height()
        painter.setPen(_pen("#404040", 2.0))
        painter.drawLine(QPointF(14, h - 16), QPointF(14 + w, h - 16))
        painter.drawLine(QPointF(14, h - 21), QPointF(14, h - 11))
        painter.drawLine(QPointF(14 + w, h - 21), QPointF(14 + w, h - 11))
        painter.drawText(QPointF(18, h - 22), f"{length_cm} cm")
        painter.restore()

    def close_view(self) -> None:
        """Disconnect from the document (napari style: views unsubscribe on close)."""
        try:
            self.doc.pattern_changed.disconnect(self._on_pattern_changed)
        except (RuntimeError, TypeError):
            pass
