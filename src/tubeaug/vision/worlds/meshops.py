"""Topology operations on Worlds: welding by position, keeping a subset of faces, subdividing.

A World is a triangle soup whose vertices are duplicated where the appearance changes (a UV seam,
another texture). Operations that must not open cracks (subdivision, displacement) therefore
treat vertices at the same position as one point: :func:`weld_ids`.
"""

from __future__ import annotations

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.vision.worlds.world import World

#: Most triangles a subdivision may produce.
MAX_TRIANGLES = 3_000_000
_MAX_PASSES = 64


def weld_ids(world: World) -> tuple[np.ndarray, int]:
    """Per vertex (V,) the index of its position among the distinct positions, and their count."""
    _, ids = np.unique(world.vertices, axis=0, return_inverse=True)
    ids = ids.reshape(-1)
    return ids.astype(np.int64), int(ids.max()) + 1


def keep_faces(world: World, keep: np.ndarray, name: str | None = None) -> World:
    """The World with only the faces where ``keep`` (F,) is true and the vertices they use."""
    sel = world.faces[np.asarray(keep, bool)]
    require(len(sel) > 0, "degrade", "would remove every triangle")
    used, inverse = np.unique(sel, return_inverse=True)
    return World(world.vertices[used], inverse.reshape(sel.shape), world.uv[used],
                 world.layer[used], world.shade[used], world.textures, name or world.name)


def longest_edge(world: World) -> float:
    """The longest triangle edge [m]."""
    t = world.vertices[world.faces].astype(np.float64)
    return float(np.linalg.norm(t - np.roll(t, -1, axis=1), axis=2).max())


def subdivide(world: World, max_edge_m: float, max_triangles: int = MAX_TRIANGLES) -> World:
    """Split triangles until no edge is longer than ``max_edge_m`` [m]; the surface is unchanged.

    Each pass halves every edge longer than the limit (a new vertex at its midpoint) and splits
    each triangle by how many of its edges were halved: into 2 (one), 3 (two; the quad is cut
    along its shorter diagonal) or 4 (three). Whether an edge is halved depends only on its end
    positions, so the two triangles that share an edge (also across a UV seam, where their
    vertices are distinct copies) split it alike and no crack or T-junction appears. New
    vertices interpolate their edge's UV and shade linearly (exact for a planar triangle, so the
    rendered image does not change) and take the texture layer of the edge's first vertex. The
    winding of every triangle is kept.

    Raises:
        ConfigError: ``max_edge_m`` not positive, or the result would exceed ``max_triangles``.
    """
    require(bool(np.isfinite(max_edge_m)) and max_edge_m > 0, "degrade.max_edge_m",
            f"must be a positive length [m], got {max_edge_m}")
    estimate = float(world.face_areas.sum()) / (0.2 * max_edge_m**2) + world.n_triangles
    require(estimate <= max_triangles, "degrade.max_edge_m",
            f"{max_edge_m:g} m would cut {world.name} ({world.face_areas.sum():.4g} m^2) into "
            f"about {estimate:.3g} triangles, more than {max_triangles}")
    pos = world.vertices.astype(np.float64)
    uv = world.uv.astype(np.float64)
    shade = world.shade.astype(np.float64)
    layer = world.layer.copy()
    faces = world.faces.astype(np.int64)
    for _ in range(_MAX_PASSES):
        t = pos[faces]
        marked = np.linalg.norm(t - np.roll(t, -1, axis=1), axis=2) > max_edge_m  # edge i: i, i+1
        if not marked.any():
            break
        faces, pos, uv, shade, layer = _split_pass(faces, marked, pos, uv, shade, layer)
        if len(faces) > max_triangles:
            raise ConfigError("degrade.max_edge_m", f"subdividing {world.name} passed "
                                                    f"{max_triangles} triangles")
    else:  # pragma: no cover - each pass shortens every long edge
        raise ConfigError("degrade.max_edge_m", f"subdivision did not converge in {_MAX_PASSES} "
                                                "passes")
    return World(pos.astype(np.float32), faces.astype(np.int32), uv.astype(np.float32), layer,
                 shade.astype(np.float32), world.textures, world.name)


def _split_pass(faces: np.ndarray, marked: np.ndarray, pos: np.ndarray, uv: np.ndarray,
                shade: np.ndarray, layer: np.ndarray) -> tuple[np.ndarray, ...]:
    """One pass of :func:`subdivide`: halve the marked edges (F, 3) and split their triangles."""
    n = len(pos)
    # midpoints, one per marked edge (a, b), keyed by the sorted vertex pair
    a = faces[marked]
    b = np.roll(faces, -1, axis=1)[marked]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    keys, first = np.unique(lo * n + hi, return_index=True)
    ea = a[first]  # the edge's first vertex as first met gives the layer
    ka, kb = keys // n, keys % n
    pos = np.concatenate([pos, 0.5 * (pos[ka] + pos[kb])])
    uv = np.concatenate([uv, 0.5 * (uv[ka] + uv[kb])])
    shade = np.concatenate([shade, 0.5 * (shade[ka] + shade[kb])])
    layer = np.concatenate([layer, layer[ea]])

    def mid(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return n + np.searchsorted(keys, np.minimum(p, q) * n + np.maximum(p, q))

    count = marked.sum(axis=1)
    out = [faces[count == 0]]
    rows = np.arange(3)
    # one halved edge: rotate it to (v0, v1)
    sel = count == 1
    if sel.any():
        r = np.argmax(marked[sel], axis=1)
        f = faces[sel][np.arange(sel.sum())[:, None], (rows + r[:, None]) % 3]
        m01 = mid(f[:, 0], f[:, 1])
        out += [np.stack([f[:, 0], m01, f[:, 2]], 1), np.stack([m01, f[:, 1], f[:, 2]], 1)]
    # two halved edges: rotate the whole one to (v2, v0)
    sel = count == 2
    if sel.any():
        u = np.argmin(marked[sel], axis=1)
        f = faces[sel][np.arange(sel.sum())[:, None], (rows + (u[:, None] + 1)) % 3]
        m01, m12 = mid(f[:, 0], f[:, 1]), mid(f[:, 1], f[:, 2])
        out.append(np.stack([m01, f[:, 1], m12], 1))
        short = (np.linalg.norm(pos[f[:, 0]] - pos[m12], axis=1)
                 <= np.linalg.norm(pos[m01] - pos[f[:, 2]], axis=1))
        quad = np.where(short[:, None], np.stack([f[:, 0], m01, m12], 1),
                        np.stack([f[:, 0], m01, f[:, 2]], 1))
        quad2 = np.where(short[:, None], np.stack([f[:, 0], m12, f[:, 2]], 1),
                         np.stack([m01, m12, f[:, 2]], 1))
        out += [quad, quad2]
    # three: four similar triangles
    sel = count == 3
    if sel.any():
        f = faces[sel]
        m01, m12, m20 = mid(f[:, 0], f[:, 1]), mid(f[:, 1], f[:, 2]), mid(f[:, 2], f[:, 0])
        out += [np.stack([f[:, 0], m01, m20], 1), np.stack([m01, f[:, 1], m12], 1),
                np.stack([m20, m12, f[:, 2]], 1), np.stack([m01, m12, m20], 1)]
    return np.concatenate(out), pos, uv, shade, layer
