"""Drawing the frames of an episode video with Pillow (see :mod:`tubeaug.eval.video`).

The static parts (walls, grid, dashed reference, legend) are drawn once; the flown path is drawn
segment by segment onto a persistent layer; each frame then copies that layer and draws only the
current plan, tube, vehicle, wind arrow and text, so a frame costs a few milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from tubeaug.eval.video_frames import EpisodeFrames, VideoOptions

PAD = 8  # [px] between panels and at the frame's edges
HEADER = 28  # [px] title and time strip
INFO_LINE = 16  # [px] per line of text under the camera
INFO_LINES = 6
GAUGE_WIDTH = 56  # [px] altitude gauge
VIEW_MARGIN_M = 0.4  # [m] shown beyond the walls (a vehicle that hit one stays in view)
GAUGE_MARGIN_M = 0.3  # [m] shown below the floor and above the ceiling
# top view plot area inside its panel [px]: left (y labels), right, top, bottom (x labels, legend)
VIEW_PAD = (30, 10, 8, 48)

BACKGROUND = (236, 236, 236)
PANEL = (255, 255, 255)
GRID = (226, 226, 226)
TEXT = (20, 20, 20)
MUTED = (110, 110, 110)
WALL = (200, 30, 30)
REFERENCE = (40, 40, 40)
PLAN = (20, 90, 200)
TUBE = (70, 140, 235)
TUBE_ALPHA = 90  # of 255
VEHICLE = (235, 40, 150)
WIND = (245, 130, 20)
SUCCESS = (30, 130, 60)
FAILURE = (190, 30, 30)
NEUTRAL = (90, 90, 90)
COORD_LIMIT = 1.0e4  # [px] pixel coordinates are clipped to this (diverged states)


@lru_cache(maxsize=8)
def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's default font at ``size`` px (its bitmap font where FreeType is missing)."""
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # pragma: no cover - Pillow < 10.1 or no FreeType
        return ImageFont.load_default()


class GlyphText:
    """Fast text for strings that change every frame: each character is rendered only once.

    Pillow renders a whole string through FreeType on every call (about a millisecond per
    line); here a line's mask is the concatenation of cached glyph masks, each as wide as the
    glyph's advance, pasted once. Kerning is ignored (the default font's advances are whole
    pixels anyway).
    """

    def __init__(self, size: int) -> None:
        self.font = font(size)
        if isinstance(self.font, ImageFont.FreeTypeFont):
            ascent, descent = self.font.getmetrics()
            self.height = ascent + descent
        else:  # pragma: no cover - the bitmap font (no FreeType) has no metrics: its bbox
            self.height = self.font.getbbox("Ag")[3]
        self._glyphs: dict[str, np.ndarray] = {}

    def _glyph(self, ch: str) -> np.ndarray:
        g = self._glyphs.get(ch)
        if g is None:
            advance = max(int(round(self.font.getlength(ch))), 0)
            im = Image.new("L", (advance, self.height), 0)
            if advance:
                ImageDraw.Draw(im).text((0, 0), ch, fill=255, font=self.font)
            g = self._glyphs[ch] = np.asarray(im)
        return g

    def width(self, text: str) -> int:
        """Advance width of ``text`` [px]."""
        return sum(self._glyph(ch).shape[1] for ch in text)

    def draw(self, img: Image.Image, xy: tuple[float, float], text: str,
             fill: tuple[int, int, int], anchor: str = "la") -> None:
        """Draw ``text`` at xy; anchor: "l"/"r" (left/right) then "a"/"m" (top/middle)."""
        if not text:
            return
        line = np.concatenate([self._glyph(ch) for ch in text], axis=1)
        left, top = xy
        if anchor[0] == "r":
            left -= line.shape[1]
        if anchor[1] == "m":
            top -= self.height / 2
        left, top = int(round(left)), int(round(top))
        img.paste(fill, (left, top, left + line.shape[1], top + line.shape[0]),
                  Image.fromarray(line))


PixelBox = tuple[int, int, int, int]
"""(left, top, right, bottom) in frame pixels, right and bottom exclusive."""


@dataclass(frozen=True)
class VideoLayout:
    """Where each panel lies in a video frame, and the top view's world-to-pixel map.

    Attributes:
        width, height: frame size [px], both even (yuv420p).
        camera_box: the upscaled camera image.
        top_view_box: the top view panel (its plot area is inset by ``VIEW_PAD``).
        gauge_box: the altitude gauge.
        px_per_m: top view scale [px/m] (x right, y up).
        view_min: world (x, y) [m] of the plot area's lower-left corner.
        view_max: world (x, y) [m] of its upper-right corner.
        z_range: (z at the gauge's bottom, z at its top) [m].
    """

    width: int
    height: int
    camera_box: PixelBox
    top_view_box: PixelBox
    gauge_box: PixelBox
    px_per_m: float
    view_min: tuple[float, float]
    view_max: tuple[float, float]
    z_range: tuple[float, float]

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Frame pixel coordinates (..., 2) of world positions xy (..., 2) [m] in the top view."""
        xy = np.asarray(xy, dtype=float)
        left, top = self.top_view_box[0] + VIEW_PAD[0], self.top_view_box[1] + VIEW_PAD[2]
        px = left + (xy[..., 0] - self.view_min[0]) * self.px_per_m
        py = top + (self.view_max[1] - xy[..., 1]) * self.px_per_m
        return np.clip(np.stack([px, py], axis=-1), -COORD_LIMIT, COORD_LIMIT)

    def z_to_pixel(self, z: float) -> float:
        """Frame row of altitude z [m] on the gauge."""
        top = self.gauge_box[1] + VIEW_PAD[2]
        bottom = self.gauge_box[3] - VIEW_PAD[3]
        lo, hi = self.z_range
        return float(np.clip(bottom - (z - lo) / (hi - lo) * (bottom - top),
                             -COORD_LIMIT, COORD_LIMIT))


def video_layout(frames: EpisodeFrames, options: VideoOptions | None = None) -> VideoLayout:
    """The frame layout for ``frames`` with ``options``."""
    o = options or VideoOptions()
    h, w = frames.image_size
    cam_w, cam_h = w * o.camera_scale, h * o.camera_scale
    view_min = (float(frames.lower[0]) - VIEW_MARGIN_M, float(frames.lower[1]) - VIEW_MARGIN_M)
    view_max = (float(frames.upper[0]) + VIEW_MARGIN_M, float(frames.upper[1]) + VIEW_MARGIN_M)
    plot_h = o.view_height - VIEW_PAD[2] - VIEW_PAD[3]
    scale = plot_h / (view_max[1] - view_min[1])
    panel_w = VIEW_PAD[0] + VIEW_PAD[1] + int(np.ceil((view_max[0] - view_min[0]) * scale))
    body_h = max(cam_h + INFO_LINES * INFO_LINE + 4, o.view_height)
    camera = (PAD, HEADER, PAD + cam_w, HEADER + cam_h)
    view_left = camera[2] + PAD
    top_view = (view_left, HEADER, view_left + panel_w, HEADER + o.view_height)
    gauge = (top_view[2] + PAD, HEADER, top_view[2] + PAD + GAUGE_WIDTH, top_view[3])
    width, height = gauge[2] + PAD, HEADER + body_h + PAD
    return VideoLayout(
        width=width + width % 2, height=height + height % 2, camera_box=camera,
        top_view_box=top_view, gauge_box=gauge, px_per_m=float(scale), view_min=view_min,
        view_max=view_max, z_range=(float(frames.lower[2]) - GAUGE_MARGIN_M,
                                    float(frames.upper[2]) + GAUGE_MARGIN_M))


def _points(px: np.ndarray) -> list[float]:
    """Flat [x0, y0, x1, y1, ...] as Pillow's drawing calls take them."""
    return np.asarray(px, dtype=float).ravel().tolist()


def dashed_polyline(draw: ImageDraw.ImageDraw, px: np.ndarray, fill: tuple[int, int, int],
                    on: float = 7.0, off: float = 5.0, width: int = 1) -> None:
    """Draw the polyline px (n, 2) [px] dashed: ``on`` px drawn, ``off`` px skipped."""
    px = px[np.all(np.isfinite(px), axis=1)]
    if len(px) < 2:
        return
    seg = np.hypot(*np.diff(px, axis=0).T)
    keep = np.concatenate([[True], seg > 1e-9])
    px = px[keep]
    if len(px) < 2:
        return
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(px, axis=0).T))])
    for a in np.arange(0.0, s[-1], on + off):
        b = min(a + on, s[-1])
        t = np.concatenate([[a], s[(s > a) & (s < b)], [b]])
        pts = np.stack([np.interp(t, s, px[:, 0]), np.interp(t, s, px[:, 1])], axis=1)
        draw.line(_points(pts), fill=fill, width=width)


def swept_boxes(px: np.ndarray, half: tuple[float, float]) -> np.ndarray:
    """Polygons (n-1, 6, 2) [px] that together cover the box (+-half) swept along px (n, 2).

    The region swept by an axis-aligned box moved along a segment is the convex hull of its
    two end boxes: a hexagon with two corners at the start, two at the end and, depending on
    the direction, one more at each. For n == 1 the single box is returned as a degenerate
    hexagon (1, 6, 2).
    """
    a, b = half
    if len(px) == 1:
        c = px[0]
        box = np.array([[-a, -b], [a, -b], [a, -b], [a, b], [-a, b], [-a, b]])
        return (c + box)[None]
    p0, p1 = px[:-1], px[1:]
    d = p1 - p0
    sx = np.where(d[:, 0] >= 0, 1.0, -1.0)[:, None]
    sy = np.where(d[:, 1] >= 0, 1.0, -1.0)[:, None]
    ax, by = sx * a, sy * b
    return np.stack([
        p0 + np.hstack([-ax, -by]), p0 + np.hstack([ax, -by]), p1 + np.hstack([ax, -by]),
        p1 + np.hstack([ax, by]), p1 + np.hstack([-ax, by]), p0 + np.hstack([-ax, by]),
    ], axis=1)


def _arrow(draw: ImageDraw.ImageDraw, start: np.ndarray, end: np.ndarray,
           fill: tuple[int, int, int], width: int = 3, head: float = 9.0) -> None:
    d = end - start
    n = float(np.hypot(*d))
    if not np.isfinite(n) or n < 2.0:
        return
    u = d / n
    v = np.array([-u[1], u[0]])
    h = min(head, n)
    base = end - u * h
    draw.line(_points(np.stack([start, base])), fill=fill, width=width)
    draw.polygon(_points(np.stack([end, base + v * h * 0.5, base - v * h * 0.5])), fill=fill)


def _speed_colours(frames: EpisodeFrames) -> tuple[np.ndarray, float]:
    """An RGB colour per state (T+1, 3) uint8 by speed (viridis) and the top speed [m/s]."""
    from matplotlib import colormaps

    speed = np.linalg.norm(frames.x[:, 3:6], axis=1)
    finite = speed[np.isfinite(speed)]
    vmax = max(0.5, float(np.ceil(2.0 * finite.max()) / 2.0)) if finite.size else 0.5
    rgba = colormaps["viridis"](np.clip(np.nan_to_num(speed) / vmax, 0.0, 1.0))
    return (np.asarray(rgba)[:, :3] * 255).round().astype(np.uint8), vmax


def _outcome_colour(outcome: str) -> tuple[int, int, int]:
    if outcome == "SUCCESS":
        return SUCCESS
    if outcome in ("", "RUNNING"):
        return NEUTRAL
    return FAILURE


class FrameComposer:
    """Draws the video frame of any state of one episode.

    Frames are cheapest in increasing state order (the flown path is drawn incrementally).
    """

    def __init__(self, frames: EpisodeFrames, options: VideoOptions) -> None:
        self.f = frames
        self.o = options
        self.layout = video_layout(frames, options)
        self._colours, self._vmax = _speed_colours(frames)
        self._xy_px = self.layout.to_pixels(frames.x[:, :2])
        self._finite = np.isfinite(frames.x).all(axis=1)
        self._panel_origin = np.array(self.layout.top_view_box[:2], dtype=float)
        self._background = self._draw_background()
        self._static_panel = self._draw_static_panel()
        self._trail = self._static_panel.copy()
        self._trail_step = 0
        self._clock, self._info, self._small = GlyphText(15), GlyphText(13), GlyphText(11)

    # --- static parts -------------------------------------------------------------------------
    def _draw_background(self) -> Image.Image:
        lay, f = self.layout, self.f
        img = Image.new("RGB", (lay.width, lay.height), BACKGROUND)
        d = ImageDraw.Draw(img)
        d.text((PAD, HEADER // 2), f.title, fill=TEXT, font=font(15), anchor="lm")
        c = lay.camera_box
        d.rectangle((c[0] - 1, c[1] - 1, c[2], c[3]), outline=MUTED)
        h, w = f.image_size
        d.text((c[0], c[3] + 4), f"onboard camera {w}x{h} (x{self.o.camera_scale})", fill=TEXT,
               font=font(13))
        g = lay.gauge_box
        d.rectangle(g, fill=PANEL)
        cx = (g[0] + g[2]) // 2
        d.text((g[0] + 4, g[1] + 2), "z [m]", fill=TEXT, font=font(11))
        top, bottom = lay.z_to_pixel(lay.z_range[1]), lay.z_to_pixel(lay.z_range[0])
        d.line([(cx, top), (cx, bottom)], fill=GRID, width=3)
        for z in (float(f.lower[2]), float(f.upper[2])):
            y = lay.z_to_pixel(z)
            d.line([(cx - 12, y), (cx + 12, y)], fill=WALL, width=2)
            d.text((g[0] + 3, y + 2), f"{z:.1f}", fill=MUTED, font=font(10))
        return img

    def _local(self, px: np.ndarray) -> np.ndarray:
        return px - self._panel_origin

    def _draw_static_panel(self) -> Image.Image:
        lay, f = self.layout, self.f
        box = lay.top_view_box
        panel = Image.new("RGB", (box[2] - box[0], box[3] - box[1]), PANEL)
        d = ImageDraw.Draw(panel)
        step = 1 if lay.px_per_m >= 25 else 2
        small = font(10)
        for gx in range(int(np.ceil(lay.view_min[0])), int(np.floor(lay.view_max[0])) + 1):
            (x0, y0), (x1, y1) = self._local(lay.to_pixels(np.array(
                [[gx, lay.view_min[1]], [gx, lay.view_max[1]]])))
            d.line([(x0, y0), (x1, y1)], fill=GRID)
            if gx % step == 0:
                d.text((x0, y0 + 2), f"{gx}", fill=MUTED, font=small, anchor="mt")
        for gy in range(int(np.ceil(lay.view_min[1])), int(np.floor(lay.view_max[1])) + 1):
            (x0, y0), (x1, y1) = self._local(lay.to_pixels(np.array(
                [[lay.view_min[0], gy], [lay.view_max[0], gy]])))
            d.line([(x0, y0), (x1, y1)], fill=GRID)
            if gy % step == 0:
                d.text((x0 - 4, y0), f"{gy}", fill=MUTED, font=small, anchor="rm")
        lo, hi = self._local(lay.to_pixels(np.array([f.lower[:2], f.upper[:2]])))
        d.rectangle((lo[0], hi[1], hi[0], lo[1]), outline=WALL, width=2)
        dashed_polyline(d, self._local(lay.to_pixels(f.x_des[:, :2])), REFERENCE)
        self._draw_legend(panel, d)
        return panel

    def _draw_legend(self, panel: Image.Image, d: ImageDraw.ImageDraw) -> None:
        f = self.f
        fnt = font(11)
        y0 = panel.height - VIEW_PAD[3] + 18
        x = float(VIEW_PAD[0])
        d.text((x, y0), "path: speed 0", fill=TEXT, font=fnt, anchor="lm")
        x += d.textlength("path: speed 0", font=fnt) + 4
        bar = np.linspace(0.0, 1.0, 60)
        from matplotlib import colormaps

        rgb = (np.asarray(colormaps["viridis"](bar))[:, :3] * 255).astype(np.uint8)
        strip = Image.fromarray(np.repeat(rgb[None], 8, axis=0))
        panel.paste(strip, (int(x), int(y0 - 4)))
        x += 64
        label = f"{self._vmax:.1f} m/s"
        d.text((x, y0), label, fill=TEXT, font=fnt, anchor="lm")
        x += d.textlength(label, font=fnt) + 14
        dashed_polyline(d, np.array([[x, y0], [x + 22, y0]]), REFERENCE, on=5, off=3)
        d.text((x + 26, y0), "reference", fill=TEXT, font=fnt, anchor="lm")
        x += 26 + d.textlength("reference", font=fnt) + 14
        d.ellipse((x - 4, y0 - 4, x + 4, y0 + 4), outline=REFERENCE, width=1)
        d.text((x + 8, y0), "reference now", fill=TEXT, font=fnt, anchor="lm")
        x += 8 + d.textlength("reference now", font=fnt) + 14
        d.rectangle((x, y0 - 5, x + 14, y0 + 5), outline=WALL, width=2)
        d.text((x + 18, y0), "walls", fill=TEXT, font=fnt, anchor="lm")
        y1 = y0 + 15
        x = float(VIEW_PAD[0])
        d.ellipse((x, y1 - 5, x + 10, y1 + 5), fill=VEHICLE, outline=TEXT)
        d.text((x + 14, y1), "vehicle", fill=TEXT, font=fnt, anchor="lm")
        x += 14 + d.textlength("vehicle", font=fnt) + 14
        if f.x_bar_plan is not None:
            d.line([(x, y1), (x + 22, y1)], fill=PLAN, width=2)
            label = "plan" if f.tube_z is None else "plan and its tube"
            if f.tube_z is not None:
                d.rectangle((x, y1 - 5, x + 22, y1 + 5), outline=TUBE)
            d.text((x + 26, y1), label, fill=TEXT, font=fnt, anchor="lm")
            x += 26 + d.textlength(label, font=fnt) + 14
        if f.wind is not None:
            _arrow(d, np.array([x, y1]), np.array([x + 24, y1]), WIND, width=2, head=7)
            label = f"wind ({self.o.wind_scale:g} m per N)"
            d.text((x + 28, y1), label, fill=TEXT, font=fnt, anchor="lm")

    # --- per frame ----------------------------------------------------------------------------
    def _advance_trail(self, k: int) -> None:
        if k < self._trail_step:
            self._trail, self._trail_step = self._static_panel.copy(), 0
        d = ImageDraw.Draw(self._trail)
        for i in range(self._trail_step + 1, k + 1):
            if self._finite[i - 1] and self._finite[i]:
                seg = self._local(self._xy_px[i - 1:i + 1])
                d.line(_points(seg), fill=tuple(int(c) for c in self._colours[i]), width=2)
        self._trail_step = max(self._trail_step, k)

    def _draw_plan(self, panel: Image.Image, k: int) -> None:
        f, lay = self.f, self.layout
        if f.x_bar_plan is None or k >= f.n_steps:
            return
        plan = self._local(lay.to_pixels(f.x_bar_plan[k, :, :2]))
        if f.tube_z is not None:
            half = (float(f.tube_z[0]) * lay.px_per_m, float(f.tube_z[1]) * lay.px_per_m)
            polys = swept_boxes(plan, half)
            lo = np.clip(np.floor(polys.min(axis=(0, 1))).astype(int) - 1, 0, panel.size)
            hi = np.clip(np.ceil(polys.max(axis=(0, 1))).astype(int) + 2, 0, panel.size)
            if (hi > lo).all():  # draw the band's mask only over its bounding box
                mask = Image.new("L", (int(hi[0] - lo[0]), int(hi[1] - lo[1])), 0)
                md = ImageDraw.Draw(mask)
                for poly in polys - lo:
                    md.polygon(poly.ravel().tolist(), fill=TUBE_ALPHA)
                panel.paste(TUBE, (int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])), mask)
        d = ImageDraw.Draw(panel)
        if len(plan) > 1:
            d.line(_points(plan), fill=PLAN, width=2, joint="curve")
        e = plan[-1]
        d.ellipse((e[0] - 2, e[1] - 2, e[0] + 2, e[1] + 2), fill=PLAN)

    def _wind_at(self, k: int) -> np.ndarray | None:
        f = self.f
        if f.wind is None or f.n_steps == 0:
            return None
        return f.wind[min(k, f.n_steps - 1)]

    def _draw_vehicle(self, panel: Image.Image, k: int) -> None:
        f, lay = self.f, self.layout
        d = ImageDraw.Draw(panel)
        r = self._local(lay.to_pixels(f.x_des[k, :2]))
        d.ellipse((r[0] - 4, r[1] - 4, r[0] + 4, r[1] + 4), outline=REFERENCE, width=1)
        if not self._finite[k]:
            return
        p = self._local(self._xy_px[k])
        w = self._wind_at(k)
        if w is not None:
            tip = self._local(lay.to_pixels(f.x[k, :2] + w[:2] * self.o.wind_scale))
            _arrow(d, p, tip, WIND)
        d.ellipse((p[0] - 5, p[1] - 5, p[0] + 5, p[1] + 5), fill=VEHICLE, outline=TEXT)

    def _info_lines(self, k: int) -> list[str]:
        f = self.f
        lines: list[str] = []
        s, r = f.x[k], f.x_des[k]
        if self._finite[k]:
            lines += [
                f"p = ({s[0]:+.2f}, {s[1]:+.2f}, {s[2]:.2f}) m",
                f"|v| = {np.linalg.norm(s[3:6]):.2f} m/s (ref {np.linalg.norm(r[3:6]):.2f})",
                f"distance to ref = {np.linalg.norm(s[:3] - r[:3]):.2f} m",
                f"roll {np.degrees(s[6]):+.1f}, pitch {np.degrees(s[7]):+.1f} deg",
            ]
        else:
            lines.append("state not finite (diverged)")
        w_k = self._wind_at(k)
        if w_k is not None:
            lines.append(f"wind = {np.linalg.norm(w_k):.2f} N")
        return lines[:INFO_LINES - 1]

    def _draw_text(self, img: Image.Image, k: int) -> None:
        f, lay = self.f, self.layout
        clock = f"t = {k * f.dt:5.1f} s   step {k}/{f.n_steps}"
        self._clock.draw(img, (lay.width - PAD, HEADER // 2), clock, TEXT, anchor="rm")
        y = lay.camera_box[3] + 4 + INFO_LINE
        for line in self._info_lines(k):
            self._info.draw(img, (lay.camera_box[0], y), line, TEXT)
            y += INFO_LINE
        d = ImageDraw.Draw(img)
        g = lay.gauge_box
        cx = (g[0] + g[2]) // 2
        zr = lay.z_to_pixel(float(f.x_des[k, 2]))
        d.line([(cx - 9, zr), (cx + 9, zr)], fill=REFERENCE, width=2)
        if self._finite[k]:
            zk = lay.z_to_pixel(float(f.x[k, 2]))
            d.ellipse((cx - 5, zk - 5, cx + 5, zk + 5), fill=VEHICLE, outline=TEXT)
            self._small.draw(img, (g[0] + 3, g[3] - VIEW_PAD[3] + 18), f"{f.x[k, 2]:.2f} m",
                             TEXT, anchor="lm")

    def _draw_outcome(self, img: Image.Image) -> None:
        f, lay = self.f, self.layout
        if not f.outcome:
            return
        assert f.end_step is not None  # EpisodeFrames.__post_init__ fills in the default
        d = ImageDraw.Draw(img)
        text = f"{f.outcome} at step {f.end_step}/{f.n_steps}, t = {f.end_step * f.dt:.1f} s"
        fnt = font(22)
        v = lay.top_view_box
        cx, cy = (v[0] + v[2]) / 2, v[1] + VIEW_PAD[2] + 34
        x0, y0, x1, y1 = d.textbbox((cx, cy), text, font=fnt, anchor="mm")
        d.rectangle((x0 - 12, y0 - 8, x1 + 12, y1 + 8), fill=_outcome_colour(f.outcome))
        d.text((cx, cy), text, fill=(255, 255, 255), font=fnt, anchor="mm")

    def frame(self, k: int) -> np.ndarray:
        """The video frame (height, width, 3) uint8 RGB showing state ``k`` (0..T)."""
        f, lay = self.f, self.layout
        if not 0 <= k <= f.n_steps:
            raise IndexError(f"state {k} outside 0..{f.n_steps}")
        self._advance_trail(k)
        panel = self._trail.copy()
        self._draw_plan(panel, k)
        self._draw_vehicle(panel, k)
        img = self._background.copy()
        s = self.o.camera_scale
        cam = Image.fromarray(np.ascontiguousarray(f.images[k]))
        if s > 1:
            cam = cam.resize((cam.width * s, cam.height * s), Image.Resampling.NEAREST)
        img.paste(cam, lay.camera_box[:2])
        img.paste(panel, lay.top_view_box[:2])
        self._draw_text(img, k)
        if k == f.n_steps:
            self._draw_outcome(img)
        return np.asarray(img)
