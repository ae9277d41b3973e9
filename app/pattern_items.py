"""Items and painting of the 2D pattern view: handles, edges, panels, labels, the grid.

Scene units are cm; a panel-local point (x, y) is drawn at (x + ox, −(y + oy)) with
(ox, oy) the panel's flat-lay offset (pattern y points up, Qt's y down).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from PySide6.QtCore import QPoint, QPointF, QRect, QRectF, Qt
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
from PySide6.QtWidgets import QGraphicsItem, QGraphicsPathItem, QGraphicsRectItem

from nsm_core.colors import stitch_color
from nsm_core.panels import load_registry
from nsm_core.pattern.edit import HandleKey, mirror_partner, vertex_correspondence
from nsm_core.pattern.geometry import control_points, edge_length, sample_edge
from nsm_core.pattern.model import EdgeRef, Panel, SewingPattern
from nsm_core.pattern.svg import layout_panels

HANDLE_PX = 8.0
PICK_PX = 6  # pick tolerance around the cursor, pixels
GREY = "#b4b4b4"


def qcolor(hex_color: str, alpha: int = 255) -> QColor:
    c = QColor(hex_color)
    c.setAlpha(alpha)
    return c


def cosmetic_pen(color: QColor | str, width: float = 1.5, style=Qt.PenStyle.SolidLine) -> QPen:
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
        # Painted once into a pixmap, reused as the item moves: a drag repaints the tags
        # and handles of the moved panel on each step, and each Python paint() holds
        # the GIL that the model's job thread needs.
        self.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
        self.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
        self._font = QFont()
        self._font.setPointSizeF(8.5)
        self._font.setBold(bold)
        self._fg, self._bg = QColor(fg), qcolor(bg, bg_alpha)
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
        self.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)  # as TagItem
        self.setAcceptHoverEvents(True)
        self.setCursor(Qt.CursorShape.SizeAllCursor)
        self._fill = QColor("#ffffff") if not key.is_control else qcolor(color)
        self.setBrush(self._fill)
        self.setPen(cosmetic_pen("#303030", 1.2))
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
class Drag:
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


@dataclass
class PanelItems:
    """The scene items of one panel."""

    panel: PanelItem
    edges: list[EdgeItem] = field(default_factory=list)
    handles: dict[HandleKey, HandleItem] = field(default_factory=dict)
    ctrl_lines: dict[tuple[str, int], QGraphicsPathItem] = field(default_factory=dict)
    stitch_tags: dict[EdgeRef, TagItem] = field(default_factory=dict)
    name_tag: TagItem | None = None
    ghost: QGraphicsPathItem | None = None
    shown: tuple | None = None  # the geometry the items show (skip unchanged panels)

    def sync(self, panel: Panel, off: np.ndarray) -> None:
        """Move every item to the panel's current geometry (flat-lay offset `off`, cm)."""
        key = (panel.geometry_key(), off.tobytes())
        if key == self.shown:
            return
        self.shown = key

        def q(p) -> QPointF:
            return QPointF(float(p[0] + off[0]), float(-(p[1] + off[1])))

        name = self.panel.name
        self.panel.setPath(panel_path(panel, off))
        for i, item in enumerate(self.edges):
            item.setPath(edge_path(panel, i, off))
            tag = self.stitch_tags.get(item.ref)
            if tag is not None:
                tag.setPos(q(sample_edge(panel, panel.edges[i], 3)[1]))
        for i, v in enumerate(panel.vertices):
            self.handles[HandleKey(name, i)].setPos(q(v))
        for j, e in enumerate(panel.edges):
            cps = control_points(panel, e)
            if not len(cps):
                continue
            for c, cp in enumerate(cps):
                self.handles[HandleKey(name, c, j)].setPos(q(cp))
            # The control polygon start → controls → end shows how the curve is pulled.
            poly = [panel.vertices[e.start], *cps, panel.vertices[e.end]]
            path = QPainterPath(q(poly[0]))
            for p in poly[1:]:
                path.lineTo(q(p))
            self.ctrl_lines[(name, j)].setPath(path)
        self.name_tag.setPos(q(panel.vertices.mean(0)))


def pick_item(view, pos) -> QGraphicsItem | None:
    """Topmost handle, else edge, else panel under view position `pos` (pixels)."""
    rect = QRect(int(pos.x()) - PICK_PX, int(pos.y()) - PICK_PX, 2 * PICK_PX, 2 * PICK_PX)
    items = view.items(rect)
    for kind in (HandleItem, EdgeItem):
        hits = [i for i in items if isinstance(i, kind)]
        if hits:
            return hits[0]
    for i in view.items(QPoint(int(pos.x()), int(pos.y()))):
        if isinstance(i, PanelItem):
            return i
    return None


def preview_items(scene, pattern: SewingPattern, offsets: dict[str, np.ndarray]
                  ) -> list[QGraphicsPathItem]:
    """Dashed outlines of `pattern`'s panels at the view's flat-lay offsets."""
    out = []
    for name, panel in pattern.panels.items():
        if name not in offsets:
            continue
        item = QGraphicsPathItem(panel_path(panel, offsets[name]))
        item.setPen(cosmetic_pen("#1b1b1b", 1.6, Qt.PenStyle.DashLine))
        item.setZValue(8)
        item.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
        scene.addItem(item)
        out.append(item)
    return out


def edge_text(pattern: SewingPattern, ref: EdgeRef) -> str:
    """'front · edge 4 · 54.0 cm  (sewn to back 4: 54.0 cm)' for the length tag."""
    panel = pattern.panels[ref.panel]
    text = f"{ref.panel} · edge {ref.edge} · {edge_length(panel, panel.edges[ref.edge]):.1f} cm"
    partner = pattern.stitch_partner(ref)
    if partner is not None:
        other = pattern.panels[partner.panel]
        lp = edge_length(other, other.edges[partner.edge])
        text += f"  (sewn to {partner.panel} {partner.edge}: {lp:.1f} cm)"
    return text


def start_drag(doc, key: HandleKey, symmetric: bool, serial: int, notice) -> Drag:
    """A drag of handle `key` from the document's pattern; with `symmetric`, the mirror
    onto the partner piece (or the panel's other half), else `notice(why not)`."""
    pattern = doc.pattern
    mirror = None
    if symmetric:
        partner = mirror_partner(pattern, doc.slots, load_registry(), key.panel) \
            or key.panel  # no partner piece: the panel's own left/right halves
        match = vertex_correspondence(pattern, key.panel, partner)
        if match is not None:
            mirror = (partner, match)
        else:
            notice(f"Symmetric editing: {key.panel} and {partner} are not mirror images "
                   "(more than 3 cm apart), so this drag is not mirrored")
    return Drag(key, pattern, mirror, serial)


def add_panel_items(scene, name: str, panel: Panel, color: str, stitch_of: dict[EdgeRef, int],
                    greyed: bool, show_ghost: bool) -> PanelItems:
    """Add a panel's fill, edges, handles, control lines, tags and ghost to `scene`."""
    item = PanelItem(name, qcolor(color, 80))
    scene.addItem(item)
    out = PanelItems(item)
    edges = []
    for i, _ in enumerate(panel.edges):
        ref = EdgeRef(name, i)
        k = stitch_of.get(ref)
        if k is None:
            pen = cosmetic_pen(QColor(color).darker(160), 1.6)
        else:
            pen = cosmetic_pen(stitch_color(k), 3.0)
            tag = TagItem(str(k + 1), fg="#ffffff", bg=stitch_color(k), bg_alpha=255,
                          bold=True)
            tag.setZValue(6)
            scene.addItem(tag)
            out.stitch_tags[ref] = tag
        e = EdgeItem(ref, pen)
        scene.addItem(e)
        edges.append(e)
    out.edges = edges
    for i in range(len(panel.vertices)):
        key = HandleKey(name, i)
        h = HandleItem(key, color)
        scene.addItem(h)
        out.handles[key] = h
    for j, e in enumerate(panel.edges):
        n_ctrl = len(control_points(panel, e))
        for c in range(n_ctrl):
            key = HandleKey(name, c, j)
            h = HandleItem(key, QColor(color).darker(130).name())
            scene.addItem(h)
            out.handles[key] = h
        if n_ctrl:
            line = QGraphicsPathItem()
            line.setPen(cosmetic_pen("#808080", 1.0, Qt.PenStyle.DashLine))
            line.setZValue(4)
            line.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
            scene.addItem(line)
            out.ctrl_lines[(name, j)] = line
    label = name + (" (not in the live preview)" if greyed else "")
    tag = TagItem(label, fg="#202020", bg="#ffffff", bg_alpha=170, bold=True)
    tag.setZValue(7)
    scene.addItem(tag)
    out.name_tag = tag
    ghost = QGraphicsPathItem()
    ghost.setPen(cosmetic_pen(qcolor("#303030", 110), 1.2, Qt.PenStyle.DotLine))
    ghost.setZValue(2)
    ghost.setAcceptedMouseButtons(Qt.MouseButton.NoButton)
    ghost.setVisible(show_ghost)
    scene.addItem(ghost)
    out.ghost = ghost
    return out


def best_layout(pattern: SewingPattern, view_w: int, view_h: int) -> dict[str, np.ndarray]:
    """Flat-lay offsets whose rows best fill this view's shape (largest fit scale)."""
    vw, vh = max(view_w, 400), max(view_h, 400)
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


def warned_pen(base: QPen) -> QPen:
    """An edge of a mismatched seam: its stroke, dashed red."""
    pen = QPen(base)
    pen.setColor(QColor("#d32f2f"))
    pen.setStyle(Qt.PenStyle.DashLine)
    return pen


def configure_view(view) -> None:
    """The pattern view's rendering and interaction settings (a QGraphicsView)."""
    from PySide6.QtWidgets import QGraphicsView

    view.setRenderHints(QPainter.RenderHint.Antialiasing | QPainter.RenderHint.TextAntialiasing)
    # Only what changed is repainted (during a drag: the dragged panel, its handles and
    # tag, the ghosts): a full repaint of every antialiased path on each mouse move was
    # ~30 % of the GUI thread's painting. The scale bar sits at a fixed viewport place,
    # so a scroll (which shifts the old pixels) repaints the whole viewport.
    view.setViewportUpdateMode(QGraphicsView.ViewportUpdateMode.SmartViewportUpdate)
    for bar in (view.horizontalScrollBar(), view.verticalScrollBar()):
        bar.valueChanged.connect(lambda _v: view.viewport().update())
    view.setCacheMode(QGraphicsView.CacheModeFlag.CacheBackground)  # the grid
    view.setTransformationAnchor(QGraphicsView.ViewportAnchor.AnchorUnderMouse)
    view.setResizeAnchor(QGraphicsView.ViewportAnchor.AnchorViewCenter)
    view.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
    view.setVerticalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
    view.setMouseTracking(True)
    view.setFocusPolicy(Qt.FocusPolicy.StrongFocus)


def draw_grid(painter: QPainter, rect: QRectF, px: float) -> None:
    """Paper colour and a cm grid (1/5/10 cm minor, 10/50 cm major lines); `px` pixels/cm."""
    painter.setRenderHint(QPainter.RenderHint.Antialiasing, False)  # crisp and cheap
    painter.fillRect(rect, QColor("#fafaf7"))
    minor = next((s for s in (1.0, 5.0, 10.0, 50.0) if s * px >= 7), 100.0)
    major = 10.0 if minor < 10 else 50.0 if minor < 50 else 500.0
    for step, color in ((minor, "#ececec"), (major, "#d2d2d2")):
        painter.setPen(cosmetic_pen(color, 1.0))
        x0 = np.floor(rect.left() / step) * step
        y0 = np.floor(rect.top() / step) * step
        for x in np.arange(x0, rect.right() + step, step):
            painter.drawLine(QPointF(x, rect.top()), QPointF(x, rect.bottom()))
        for y in np.arange(y0, rect.bottom() + step, step):
            painter.drawLine(QPointF(rect.left(), y), QPointF(rect.right(), y))


def draw_scale_bar(painter: QPainter, px: float, height: int) -> None:
    """A scale bar in the lower-left corner of a view `height` pixels tall."""
    painter.save()
    painter.resetTransform()
    length_cm = next((s for s in (1, 2, 5, 10, 20, 50, 100) if s * px >= 60), 200)
    w, h = length_cm * px, height
    painter.setPen(cosmetic_pen("#404040", 2.0))
    painter.drawLine(QPointF(14, h - 16), QPointF(14 + w, h - 16))
    painter.drawLine(QPointF(14, h - 21), QPointF(14, h - 11))
    painter.drawLine(QPointF(14 + w, h - 21), QPointF(14 + w, h - 11))
    painter.drawText(QPointF(18, h - 22), f"{length_cm} cm")
    painter.restore()
