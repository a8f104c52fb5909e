"""Controlled, seeded mesh imperfections for studying how a learned policy degrades with them.

Every function maps a World to a new World (the input is not changed), is deterministic (the
same arguments and seed give byte-identical arrays) and takes its severity in physical units:

* :func:`subdivide` (re-exported from :mod:`~tubeaug.vision.worlds.meshops`): no edge longer than
  ``max_edge_m``, the surface and its rendering unchanged; needed before local degradations of a
  coarse mesh (the default room has 12 triangles).
* :func:`punch_holes`: remove a fraction of the surface AREA in round patches of a given radius
  (reconstructions lose whole regions: textureless walls, reflections, occlusions).
* :func:`vertex_noise`: Gaussian displacement of the vertices, sigma in metres.
* :func:`blur_textures`: Gaussian blur, sigma in texels or in metres on the surface;
  :func:`downsample_textures`: fewer texels by a factor.
* :func:`misalign` / :func:`random_misalign`: a rigid-plus-scale error of the whole mesh
  (registration or scale error of the reconstruction), translation [m], rotation [deg], scale.
* :func:`apply_degradation`: a :class:`~tubeaug.vision.worlds.world.Degradation` (the
  configuration, ``WorldConfig.degrade``) applied in its order; the world loader calls it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tubeaug.dynamics.state import rotmat_from_euler
from tubeaug.errors import require
from tubeaug.vision.worlds.meshops import keep_faces, longest_edge, subdivide, weld_ids
from tubeaug.vision.worlds.world import Degradation, World

__all__ = ["apply_degradation", "subdivide", "punch_holes", "vertex_noise", "blur_textures",
           "downsample_textures", "texel_density", "misalign", "random_misalign", "surface_area"]

NOISE_DIRECTIONS = ("isotropic", "normal")


def surface_area(world: World) -> float:
    """Total triangle area [m^2]."""
    return float(world.face_areas.sum())


def _replace(world: World, name: str, vertices: np.ndarray | None = None,
             textures: tuple[np.ndarray, ...] | None = None) -> World:
    return World(world.vertices if vertices is None else vertices, world.faces, world.uv,
                 world.layer, world.shade, world.textures if textures is None else textures,
                 name)


def _fine(world: World, max_edge_m: float | None) -> World:
    if max_edge_m is None or longest_edge(world) <= max_edge_m:
        return world
    return subdivide(world, max_edge_m)


def punch_holes(world: World, fraction: float, patch_radius_m: float, seed: int,
                max_edge_m: float | None = None) -> World:
    """Remove ``fraction`` of the surface area in round patches of radius ``patch_radius_m``.

    The mesh is first subdivided to edges of at most ``max_edge_m`` (default: a third of the
    radius), so that patches are round and the removed area is accurate. Patch centres are drawn
    uniformly over the remaining surface (area-weighted triangle, uniform point in it); a patch
    removes every triangle whose centroid lies within the radius of its centre (a ball, so a
    patch at a room's corner also takes some wall). Patches are added until the removed area
    reaches ``fraction`` of the total; of the last patch only its triangles nearest the centre
    are taken, so the removed area exceeds the target by less than one triangle. What is behind
    a hole shows through it (white where nothing is).

    Args:
        world: the mesh.
        fraction: share of the total surface area to remove, in [0, 0.99].
        patch_radius_m: patch radius [m].
        seed: seed of the patch centres.
        max_edge_m: subdivision before cutting [m] (None: patch_radius_m / 3).

    Raises:
        ConfigError: values out of range.
    """
    from scipy.spatial import cKDTree

    require(0.0 <= fraction <= 0.99, "degrade.fraction",
            f"must lie in [0, 0.99] (a share of the surface area), got {fraction}")
    require(bool(np.isfinite(patch_radius_m)) and patch_radius_m > 0, "degrade.patch_radius_m",
            f"must be a positive length [m], got {patch_radius_m}")
    fine = _fine(world, patch_radius_m / 3 if max_edge_m is None else max_edge_m)
    areas = fine.face_areas
    tri = fine.vertices[fine.faces].astype(np.float64)
    centroids = tri.mean(axis=1)
    tree = cKDTree(centroids)
    target = fraction * float(areas.sum())
    rng = np.random.default_rng(seed)
    removed = np.zeros(len(areas), bool)
    removed_area, patches = 0.0, 0
    while removed_area < target:
        weights = np.where(removed, 0.0, areas)
        k = rng.choice(len(areas), p=weights / weights.sum())
        s, t = rng.random(2)
        if s + t > 1:
            s, t = 1 - s, 1 - t
        centre = tri[k, 0] + s * (tri[k, 1] - tri[k, 0]) + t * (tri[k, 2] - tri[k, 0])
        near = np.asarray(tree.query_ball_point(centre, patch_radius_m), dtype=np.int64)
        near = near[~removed[near]]
        if len(near) == 0:
            near = np.array([k])
        near = near[np.argsort(np.linalg.norm(centroids[near] - centre, axis=1), kind="stable")]
        cum = removed_area + np.cumsum(areas[near])
        take = near[: int(np.searchsorted(cum, target, side="left")) + 1]
        removed[take] = True
        removed_area += float(areas[take].sum())
        patches += 1
    name = (f"{world.name}, holes {100 * fraction:g} % of the area in r = {patch_radius_m:g} m "
            f"patches ({patches}), seed {seed}")
    if not removed.any():
        return _replace(fine, name)
    return keep_faces(fine, ~removed, name)


def _vertex_normals(world: World, ids: np.ndarray, n_points: int) -> np.ndarray:
    """Area-weighted normals (P, 3) of the welded points (all copies of a position together)."""
    t = world.vertices[world.faces].astype(np.float64)
    face_n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])  # length = 2 x area
    normals = np.zeros((n_points, 3))
    for c in range(3):
        np.add.at(normals, ids[world.faces[:, c]], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)


def vertex_noise(world: World, sigma_m: float, seed: int, direction: str = "isotropic",
                 max_edge_m: float | None = None) -> World:
    """Displace every vertex by Gaussian noise of standard deviation ``sigma_m`` [m].

    Vertices at the same position (copies at UV seams, shared room edges) move together, so the
    surface stays closed. ``"isotropic"``: independent N(0, sigma^2) along x, y and z (the RMS
    displacement per axis is sigma, in 3-D sqrt(3) sigma); ``"normal"``: N(0, sigma^2) along the
    area-weighted vertex normal (the RMS displacement is sigma). Apply it to a subdivided mesh
    (``max_edge_m``, or :func:`subdivide` first): on large triangles it only tilts whole faces.

    Raises:
        ConfigError: a negative sigma or an unknown direction.
    """
    require(bool(np.isfinite(sigma_m)) and sigma_m >= 0, "degrade.sigma_m",
            f"must be a length >= 0 [m], got {sigma_m}")
    require(direction in NOISE_DIRECTIONS, "degrade.direction",
            f"must be one of {NOISE_DIRECTIONS}, got {direction!r}")
    fine = _fine(world, max_edge_m)
    ids, n_points = weld_ids(fine)
    rng = np.random.default_rng(seed)
    if direction == "isotropic":
        disp = rng.normal(0.0, sigma_m, size=(n_points, 3))
    else:
        disp = _vertex_normals(fine, ids, n_points) * rng.normal(0.0, sigma_m, size=(n_points, 1))
    verts = fine.vertices.astype(np.float64) + disp[ids]
    return _replace(fine, f"{world.name}, {direction} vertex noise {sigma_m:g} m, seed {seed}",
                    verts.astype(np.float32))


def texel_density(world: World) -> np.ndarray:
    """Texels per metre (L,) of each texture, from the UV and 3-D areas of the faces using it.

    sqrt(sum UV area x W x H / sum 3-D area) over the faces drawn with that texture; NaN for a
    texture no face uses.
    """
    out = np.full(len(world.textures), np.nan)
    uv = world.uv[world.faces].astype(np.float64)
    uv_area = 0.5 * np.abs((uv[:, 1, 0] - uv[:, 0, 0]) * (uv[:, 2, 1] - uv[:, 0, 1])
                           - (uv[:, 2, 0] - uv[:, 0, 0]) * (uv[:, 1, 1] - uv[:, 0, 1]))
    face_layer = world.layer[world.faces[:, 0]]
    areas = world.face_areas
    for k, tex in enumerate(world.textures):
        sel = face_layer == k
        if sel.any() and areas[sel].sum() > 0:
            out[k] = np.sqrt(uv_area[sel].sum() * tex.size / areas[sel].sum())
    return out


def blur_textures(world: World, sigma_texels: float | None = None,
                  sigma_m: float | None = None) -> World:
    """Gaussian blur of every texture: ``sigma_texels`` [texels], or ``sigma_m`` [m] on the surface.

    With ``sigma_m`` each texture's sigma is sigma_m x its :func:`texel_density`, so the blur has
    the same physical size on every surface (floor and walls of the default room differ 2x).
    Edges are extended by reflection. Give exactly one of the two.

    Raises:
        ConfigError: neither or both given, or a negative sigma.
    """
    from scipy.ndimage import gaussian_filter

    require((sigma_texels is None) != (sigma_m is None), "degrade.sigma",
            "give exactly one of sigma_texels [texels] and sigma_m [m]")
    value = sigma_texels if sigma_texels is not None else sigma_m
    assert value is not None  # exactly one of the two is given
    require(bool(np.isfinite(value)) and value >= 0, "degrade.sigma",
            f"must be >= 0, got {value}")
    if sigma_m is not None:
        sigmas = np.nan_to_num(texel_density(world) * sigma_m, nan=0.0)
        what = f"{sigma_m:g} m"
    else:
        sigmas = np.full(len(world.textures), float(value))  # value is sigma_texels
        what = f"{sigma_texels:g} texels"
    textures = tuple(
        t if s == 0 else np.clip(np.rint(gaussian_filter(t.astype(np.float32), float(s),
                                                          mode="reflect")), 0, 255)
        .astype(np.uint8) for t, s in zip(world.textures, sigmas, strict=True))
    return _replace(world, f"{world.name}, texture blur {what}", textures=textures)


def downsample_textures(world: World, factor: float) -> World:
    """Every texture with ``factor`` times fewer texels along each side (box filter, >= 1 texel).

    The renderer magnifies the smaller texture bilinearly: what a lower-resolution capture gives.

    Raises:
        ConfigError: a factor below 1.
    """
    from PIL import Image

    require(bool(np.isfinite(factor)) and factor >= 1, "degrade.factor",
            f"must be >= 1 (1 keeps the resolution), got {factor}")

    def down(t: np.ndarray) -> np.ndarray:
        h, w = t.shape
        size = (max(1, int(round(w / factor))), max(1, int(round(h / factor))))
        if size == (w, h):
            return t
        return np.asarray(Image.fromarray(t).resize(size, Image.Resampling.BOX))

    return _replace(world, f"{world.name}, textures / {factor:g}",
                    textures=tuple(down(t) for t in world.textures))


def misalign(world: World, translation_m: Sequence[float] = (0.0, 0.0, 0.0),
             rotation_deg: Sequence[float] = (0.0, 0.0, 0.0), scale_error: float = 0.0,
             pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> World:
    """Move the whole mesh: p' = pivot + (1 + scale_error) R (p - pivot) + translation_m.

    Args:
        world: the mesh.
        translation_m: translation [m, world frame].
        rotation_deg: ZYX Euler angles (roll about x, pitch about y, yaw about z) [deg],
            R = Rz Ry Rx, about ``pivot``.
        scale_error: relative scale error (0.02: the mesh is 2 % too large), > -1.
        pivot: the fixed point of the rotation and scale [m] (default: the world origin, the
            centre of the flight area).

    Raises:
        ConfigError: malformed vectors or a scale error <= -1.
    """
    t = np.asarray(translation_m, dtype=float)
    e = np.asarray(rotation_deg, dtype=float)
    c = np.asarray(pivot, dtype=float)
    for name, v in (("translation_m", t), ("rotation_deg", e), ("pivot", c)):
        require(v.shape == (3,) and bool(np.all(np.isfinite(v))), f"degrade.{name}",
                f"must be three finite numbers, got {v.tolist()}")
    require(bool(np.isfinite(scale_error)) and scale_error > -1, "degrade.scale_error",
            f"must be > -1 (a relative error), got {scale_error}")
    r = rotmat_from_euler(*np.radians(e))
    return _moved(world, (1.0 + scale_error) * r, t, c,
                  f"{world.name}, misaligned by t = {np.round(t, 4).tolist()} m, rotation "
                  f"{np.round(e, 4).tolist()} deg, scale x {1 + scale_error:g}")


def _moved(world: World, a: np.ndarray, t: np.ndarray, pivot: np.ndarray, name: str) -> World:
    p = world.vertices.astype(np.float64) - pivot
    return _replace(world, name, (p @ a.T + pivot + t).astype(np.float32))


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def random_misalign(world: World, translation_m: float, rotation_deg: float, scale_error: float,
                    seed: int, pivot: Sequence[float] = (0.0, 0.0, 0.0)) -> World:
    """A misalignment of exactly the given sizes in random directions.

    The translation has length ``translation_m`` [m] along a uniformly random direction, the
    rotation the angle ``rotation_deg`` [deg] about a uniformly random axis through ``pivot``,
    and the scale is 1 + scale_error or 1 - scale_error (a random sign, ``scale_error`` in
    [0, 1)). The World's name records what was drawn.
    """
    require(translation_m >= 0 and rotation_deg >= 0 and 0 <= scale_error < 1,
            "degrade.misalignment", "sizes must be >= 0 (and the scale error < 1), got "
            f"{translation_m} m, {rotation_deg} deg, {scale_error}")
    rng = np.random.default_rng(seed)
    direction, axis = _unit(rng), _unit(rng)
    sign = 1.0 if rng.random() < 0.5 else -1.0
    angle = np.radians(rotation_deg)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    r = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)  # Rodrigues
    scale = 1.0 + sign * scale_error
    t = translation_m * direction
    return _moved(world, scale * r, t, np.asarray(pivot, dtype=float),
                  f"{world.name}, misaligned by t = {np.round(t, 4).tolist()} m, "
                  f"{rotation_deg:g} deg about {np.round(axis, 4).tolist()}, scale x {scale:g}, "
                  f"seed {seed}")


def apply_degradation(world: World, d: Degradation) -> World:
    """``world`` with the degradations of ``d`` (see :class:`Degradation` for the order)."""
    if d.local:
        world = subdivide(world, d.max_edge_m)
    if d.holes > 0:
        world = punch_holes(world, d.holes, d.hole_radius_m, d.seed, max_edge_m=d.max_edge_m)
    if d.vertex_noise_m > 0:
        world = vertex_noise(world, d.vertex_noise_m, d.seed + 1, max_edge_m=d.max_edge_m)
    if d.blur_m > 0:
        world = blur_textures(world, sigma_m=d.blur_m)
    if d.texture_factor > 1:
        world = downsample_textures(world, d.texture_factor)
    if any(d.translation_m) or any(d.rotation_deg) or d.scale_error:
        world = misalign(world, d.translation_m, d.rotation_deg, d.scale_error)
    return world
