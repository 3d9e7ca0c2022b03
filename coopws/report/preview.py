"""A 3D figure's static preview, drawn at build time: its surfaces and markers seen from plotly's
default camera, as a PNG (Pillow, no browser). A page shows the preview and draws the interactive
WebGL scene on a click: in software WebGL (the usual headless or GPU-less browser) each scene costs
seconds, a picture almost nothing. The PNG bytes depend only on the figure (two builds agree).
"""

from __future__ import annotations

import io

import numpy as np
from PIL import Image, ImageColor, ImageDraw, ImageFont

EYE = np.array([1.25, 1.25, 1.25])  # plotly's default scene camera; the box is [-0.5, 0.5]³
SUPERSAMPLE = 2  # drawn at twice the size, then reduced: smooth edges without anti-aliasing
BOX = "#c9ced8"  # the scene box's edges
LABEL = "#5b6577"  # the axis names


def previewable(fig) -> bool:
    """Whether ``fig`` has traces and the preview draws each: surfaces and 3D markers (no lines)."""
    return bool(fig.data) and all(
        tr.type == "surface" or (tr.type == "scatter3d" and (tr.mode or "markers") == "markers")
        for tr in fig.data
    )


def _rgb(colour) -> tuple[int, int, int]:
    return ImageColor.getrgb(colour)[:3] if isinstance(colour, str) else (120, 120, 120)


def _scale_colours(values: np.ndarray, trace) -> list[tuple[int, int, int]]:
    """Each value's colour on the trace's colourscale (a stop's colour up to the next stop)."""
    stops = [(float(p), _rgb(c)) for p, c in trace.colorscale]
    lo = trace.cmin if trace.cmin is not None else float(np.nanmin(values))
    hi = trace.cmax if trace.cmax is not None else float(np.nanmax(values))
    t = (values - lo) / ((hi - lo) or 1.0)
    pos = np.array([p for p, _ in stops])
    idx = np.clip(np.searchsorted(pos, t, side="right") - 1, 0, len(stops) - 1)
    return [stops[i][1] for i in idx]


class _Camera:
    """Maps data coordinates into the normalised box (the scene's aspect mode) and then to pixels
    through a perspective view from EYE towards the origin, z up."""

    def __init__(self, points: np.ndarray, aspect: str, size: tuple[int, int]):
        lo, hi = points.min(axis=0), points.max(axis=0)
        self.mid, span = (lo + hi) / 2, np.maximum(hi - lo, 1e-12)
        # "cube": every axis spans the box; "data": one scale for all, the longest spans it
        self.scale = 1 / span if aspect == "cube" else np.full(3, 1 / span.max())
        self.corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        forward = -EYE / np.linalg.norm(EYE)
        right = np.cross(forward, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        self.basis = np.stack([right, np.cross(right, forward), forward])
        self.size = size
        view = self.view(self.corners)
        self.focal = 1.0 / np.abs(view[:, :2] / view[:, 2:3]).max()  # the box fills the image

    def view(self, p: np.ndarray) -> np.ndarray:
        """Camera coordinates (right, up, depth) of data points (n, 3)."""
        return ((p - self.mid) * self.scale - EYE) @ self.basis.T

    def pixels(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel positions (n, 2) and depths (n,) of data points (n, 3)."""
        v = self.view(p)
        w, h = self.size
        half = 0.46 * min(w, h)  # a margin around the box
        xy = v[:, :2] / v[:, 2:3] * self.focal
        return np.stack([w / 2 + half * xy[:, 0], h / 2 - half * xy[:, 1]], axis=1), v[:, 2]


def _surface_quads(trace) -> list[tuple[np.ndarray, tuple]]:
    """(corner points (4, 3), colour) for each grid cell of a surface whose four corners are
    finite; the cell takes its first corner's surfacecolor."""
    X, Y, Z = (np.asarray(v, dtype=float) for v in (trace.x, trace.y, trace.z))
    C = np.asarray(trace.surfacecolor if trace.surfacecolor is not None else Z, dtype=float)
    pts = np.stack([X, Y, Z], axis=-1)
    corners = np.stack([pts[:-1, :-1], pts[:-1, 1:], pts[1:, 1:], pts[1:, :-1]], axis=2)
    corners = corners.reshape(-1, 4, 3)
    values = C[:-1, :-1].ravel()
    keep = np.isfinite(corners).all(axis=(1, 2)) & np.isfinite(values)
    colours = _scale_colours(values[keep], trace)
    return list(zip(corners[keep], colours))


def _primitives(fig) -> tuple[list, list]:
    """The figure's quads (corners, colour) and markers (point, colour, radius)."""
    quads, markers = [], []
    for tr in fig.data:
        if tr.visible is False:
            continue
        if tr.type == "surface":
            quads += _surface_quads(tr)
            continue
        pts = np.stack([np.asarray(getattr(tr, a), dtype=float) for a in "xyz"], axis=1)
        colour, size = _rgb(tr.marker.color), (tr.marker.size or 6)
        markers += [(p, colour, size / 2) for p in pts if np.isfinite(p).all()]
    return quads, markers


def preview_png(fig, width: int, height: int) -> bytes:
    """The PNG of ``fig``'s surfaces and markers (far to near) inside its scene box."""
    quads, markers = _primitives(fig)
    parts = [q for q, _ in quads] + [m[0][None] for m in markers]
    points = np.vstack(parts) if parts else np.zeros((1, 3))
    aspect = fig.layout.scene.aspectmode or "auto"
    s = SUPERSAMPLE
    cam = _Camera(points, "data" if aspect == "data" else "cube", (width * s, height * s))
    image = Image.new("RGB", (width * s, height * s), "white")
    draw = ImageDraw.Draw(image)
    box, _ = cam.pixels(cam.corners)
    for i in range(8):  # the box's 12 edges: corners that differ in one coordinate
        for j in (i ^ 1, i ^ 2, i ^ 4):
            if j > i:
                draw.line([tuple(box[i]), tuple(box[j])], fill=BOX, width=s)
    corners = np.array([q for q, _ in quads]).reshape(-1, 3)
    quad_xy, quad_depth = cam.pixels(corners) if len(quads) else (np.zeros((0, 2)), np.zeros(0))
    quad_xy, quad_depth = quad_xy.reshape(-1, 4, 2), quad_depth.reshape(-1, 4).mean(axis=1)
    marks = np.array([m[0] for m in markers]).reshape(-1, 3)
    mark_xy, mark_depth = cam.pixels(marks) if len(markers) else (np.zeros((0, 2)), np.zeros(0))
    # (depth, kind, index), drawn from the farthest; a marker just in front of its own cell
    items = [(float(d), 0, k) for k, d in enumerate(quad_depth)]
    items += [(float(d) - 1e-6, 1, k) for k, d in enumerate(mark_depth)]
    items.sort(key=lambda it: (-it[0], it[1], it[2]))
    for _, kind, k in items:
        if kind == 0:
            colour = quads[k][1]
            draw.polygon([tuple(p) for p in quad_xy[k]], fill=colour, outline=colour)
        else:
            (x, y), r = mark_xy[k], markers[k][2] * s
            draw.ellipse([x - r, y - r, x + r, y + r], fill=markers[k][1])
    font = ImageFont.load_default(size=13 * s)
    # each axis named just past the far end of its edge from corner 0
    for axis, j in zip("xyz", (4, 2, 1)):
        (x, y) = box[0] + 1.08 * (box[j] - box[0])
        draw.text((x, y), axis, fill=LABEL, font=font, anchor="mm")
    image = image.resize((width, height), Image.LANCZOS)
    out = io.BytesIO()
    image.save(out, format="PNG", optimize=True)
    return out.getvalue()
