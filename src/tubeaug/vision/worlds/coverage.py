"""Does a world lie under the flight? The part of the figure-eight's area a downward camera sees.

A mesh file that loads but lies elsewhere (a wrong scale, up axis or translation: the typical
mistakes with a reconstruction's arbitrary frame) renders as white images. ``flight_area_coverage``
measures, on a grid over the figure-eight's bounding rectangle, the fraction of points above which
a vertical ray from the flight height meets a surface below it, within the camera's range;
``require_flight_area_coverage`` refuses a world below a minimum with a message that states the
mesh's bounds after its transform.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.vision.worlds.world import World

#: Most (triangle, grid point) candidate pairs tested at once (memory bound).
_CHUNK = 2_000_000


@dataclass(frozen=True)
class FlightArea:
    """The area flown over, seen from above.

    Defaults: the figure-eight :class:`tubeaug.trajectories.lemniscate.Lemniscate` (x in
    [-a, a] = [-4, 4] m, y in [-b, b] = [-2, 2] m at height 1.5 m) and the camera's far plane.

    Attributes:
        x: x range [m, world frame].
        y: y range [m, world frame].
        height: flight height [m]; surfaces below it count.
        depth: farthest a surface may lie below ``height`` and still count [m] (camera.far).
        spacing: grid spacing [m].
    """

    x: tuple[float, float] = (-4.0, 4.0)
    y: tuple[float, float] = (-2.0, 2.0)
    height: float = 1.5
    depth: float = 10.0
    spacing: float = 0.1

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            lo, hi = getattr(self, name)
            require(bool(np.isfinite(lo) and np.isfinite(hi)) and hi > lo,
                    f"flight_area.{name}", f"must be a finite range lo < hi, got {(lo, hi)}")
        require(bool(np.isfinite(self.height)), "flight_area.height", "must be finite")
        require(self.depth > 0, "flight_area.depth", "must be positive")
        require(self.spacing > 0, "flight_area.spacing", "must be positive")

    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres along x (nx,) and y (ny,) [m]."""
        def axis(lo: float, hi: float) -> np.ndarray:
            n = max(1, int(round((hi - lo) / self.spacing)))
            return lo + (np.arange(n) + 0.5) * (hi - lo) / n

        return axis(*self.x), axis(*self.y)

    def describe(self) -> str:
        return (f"x in [{self.x[0]:g}, {self.x[1]:g}] m, y in [{self.y[0]:g}, {self.y[1]:g}] m, "
                f"seen looking down from z = {self.height:g} m, surfaces down to "
                f"{self.depth:g} m below")


@dataclass(frozen=True)
class Coverage:
    """How much of a FlightArea a world covers.

    Attributes:
        fraction: covered fraction of the grid points, in [0, 1].
        bounds: the world's bounding box (2, 3) [min; max] [m, world frame].
        area: the flight area measured.
    """

    fraction: float
    bounds: np.ndarray
    area: FlightArea

    def message(self, name: str) -> str:
        (x0, y0, z0), (x1, y1, z1) = self.bounds
        return (f"{name}: covers {100 * self.fraction:.1f} % of the flight area "
                f"({self.area.describe()}); after its transform the mesh spans "
                f"x [{x0:.3g}, {x1:.3g}], y [{y0:.3g}, {y1:.3g}], z [{z0:.3g}, {z1:.3g}] m: "
                "check world.scale, world.up ('y' for glTF and other y-up files), "
                "world.rotation_deg and world.translation (or world.matrix)")


def flight_area_coverage(world: World, area: FlightArea | None = None) -> Coverage:
    """The fraction of ``area`` above which a downward ray meets the world (0 to 1).

    A grid point (x, y) counts where some triangle, projected onto the xy plane, contains it and
    its surface there lies at z in [height - depth, height). Vertical triangles (walls) project
    onto lines and count for nothing; a camera still sees them at the image border.
    """
    area = area or FlightArea()
    gx, gy = area.grid()
    hit = np.zeros((len(gx), len(gy)), bool)
    tri = world.vertices[world.faces].astype(np.float64)  # (F, 3, 3)
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    keep = ((lo[:, 2] < area.height) & (hi[:, 2] >= area.height - area.depth)
            & (hi[:, 0] >= gx[0]) & (lo[:, 0] <= gx[-1])
            & (hi[:, 1] >= gy[0]) & (lo[:, 1] <= gy[-1]))
    tri, lo, hi = tri[keep], lo[keep], hi[keep]
    step_x = gx[1] - gx[0] if len(gx) > 1 else 1.0
    step_y = gy[1] - gy[0] if len(gy) > 1 else 1.0
    i0 = np.clip(np.ceil((lo[:, 0] - gx[0]) / step_x - 1e-9), 0, len(gx) - 1).astype(np.int64)
    i1 = np.clip(np.floor((hi[:, 0] - gx[0]) / step_x + 1e-9), 0, len(gx) - 1).astype(np.int64)
    j0 = np.clip(np.ceil((lo[:, 1] - gy[0]) / step_y - 1e-9), 0, len(gy) - 1).astype(np.int64)
    j1 = np.clip(np.floor((hi[:, 1] - gy[0]) / step_y + 1e-9), 0, len(gy) - 1).astype(np.int64)
    ni, nj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    counts = ni * nj
    start = 0
    while start < len(tri):
        # triangles whose candidate points fit in one chunk (at least one triangle)
        csum = np.cumsum(counts[start:])
        stop = start + max(1, int(np.searchsorted(csum, _CHUNK, side="right")))
        _mark(hit, gx, gy, tri[start:stop], i0[start:stop], j0[start:stop], nj[start:stop],
              counts[start:stop], area)
        start = stop
    return Coverage(float(hit.mean()), world.bounds.astype(float), area)


def _mark(hit: np.ndarray, gx: np.ndarray, gy: np.ndarray, tri: np.ndarray, i0: np.ndarray,
          j0: np.ndarray, nj: np.ndarray, counts: np.ndarray, area: FlightArea) -> None:
    """Set ``hit`` at the grid points inside the triangles (2-D barycentric test, depth range)."""
    total = int(counts.sum())
    if total == 0:
        return
    k = np.repeat(np.arange(len(tri)), counts)
    r = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    ii = i0[k] + r // np.maximum(nj[k], 1)
    jj = j0[k] + r % np.maximum(nj[k], 1)
    a, b, c = tri[k, 0], tri[k, 1], tri[k, 2]
    px, py = gx[ii], gy[jj]
    e1x, e1y, e2x, e2y = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], c[:, 0] - a[:, 0], c[:, 1] - a[:, 1]
    det = e1x * e2y - e1y * e2x
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    dx, dy = px - a[:, 0], py - a[:, 1]
    s = (dx * e2y - dy * e2x) / det
    t = (e1x * dy - e1y * dx) / det
    eps = 1e-9
    inside = ok & (s >= -eps) & (t >= -eps) & (s + t <= 1 + eps)
    z = a[:, 2] + s * (b[:, 2] - a[:, 2]) + t * (c[:, 2] - a[:, 2])
    inside &= (z < area.height) & (z >= area.height - area.depth)
    hit[ii[inside], jj[inside]] = True


def require_flight_area_coverage(world: World, min_fraction: float = 0.01,
                                 area: FlightArea | None = None,
                                 field: str = "world.source") -> Coverage:
    """The world's Coverage, or a ConfigError for ``field`` when it covers < ``min_fraction``.

    The message gives the covered percentage, the area and the mesh's bounds after its
    transform, and names the placement fields to check.
    """
    require(0.0 <= min_fraction <= 1.0, "min_fraction", f"must lie in [0, 1], got {min_fraction}")
    cov = flight_area_coverage(world, area)
    if cov.fraction < min_fraction or cov.fraction == 0.0:
        raise ConfigError(field, cov.message(world.name))
    return cov
