"""Worlds the camera looks at: the procedural default room, or a textured mesh file.

A :class:`World` is one triangle soup in the world frame (z up, metres) with a grayscale
appearance: each vertex has texture coordinates into one of the world's luminance textures (or
none) and a luminance factor (vertex colour). Texture images are stored as images (row 0 at the
top) and UVs as in OBJ/glTF-via-trimesh (v = 0 at the bottom row of the image); the renderer flips
the image on upload, because GL's texture row 0 is the first row uploaded. Luminance is Rec. 601
(Y = 0.299 R + 0.587 G + 0.114 B), the camera being grayscale.

:func:`tubeaug.vision.worlds.loader.build_world` turns a :class:`WorldConfig` into a World: the
procedural room (:mod:`tubeaug.vision.worlds.room`) or a mesh file
(:mod:`tubeaug.vision.worlds.meshfile`), with the imperfections of
:class:`Degradation` applied (:mod:`tubeaug.vision.worlds.degrade`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from tubeaug.errors import require
from tubeaug.vision.textures.mosaic import MosaicConfig
from tubeaug.vision.worlds.lights import Lighting, named_lighting
from tubeaug.vision.worlds.placement import (
    UP_AXES,
    Matrix4,
    as_matrix4,
    file_to_world,
    similarity_matrix,
    similarity_parts,
)

Vec3 = tuple[float, float, float]

#: Surfaces of the procedural room (:mod:`tubeaug.vision.worlds.room`): ``"mosaic"`` (the
#: default: locally unique photo mosaics everywhere), ``"pitch"`` (a striped sports pitch with
#: white lines under plain painted walls), ``"concrete"`` (a plain concrete floor with a few dark
#: tape crosses under plain painted walls), ``"carpet"`` (quarter-turned carpet tiles, periodic
#: in x and y, no markings; :mod:`tubeaug.vision.textures.plain`).
RoomStyle = Literal["mosaic", "pitch", "concrete", "carpet"]
ROOM_STYLES: tuple[str, ...] = ("mosaic", "pitch", "concrete", "carpet")


@dataclass(frozen=True)
class Degradation:
    """Mesh imperfections as configuration: applied in this order, each off at its default.

    :attr:`WorldConfig.degrade` holds one, so a degraded room is declared in a preset like any
    world; the loader applies it after placing the mesh
    (:func:`tubeaug.vision.worlds.degrade.apply_degradation`).

    Attributes:
        max_edge_m: subdivide to edges of at most this before holes and vertex noise [m]; a
            coarse room (12 triangles) must be subdivided for local degradations, and the
            renderer's cost grows with the triangle count.
        holes: fraction of the surface area removed, in round patches.
        hole_radius_m: radius of the patches [m].
        vertex_noise_m: Gaussian vertex displacement, standard deviation [m].
        blur_m: Gaussian texture blur, sigma on the surface [m].
        texture_factor: textures with this many times fewer texels per side (1: unchanged).
        translation_m: misalignment of the whole mesh [m].
        rotation_deg: misalignment rotation, ZYX Euler [deg] about the world origin.
        scale_error: relative scale error of the whole mesh (0.05: 5 % too large).
        seed: seed of the random degradations.
    """

    max_edge_m: float = 0.25
    holes: float = 0.0
    hole_radius_m: float = 0.5
    vertex_noise_m: float = 0.0
    blur_m: float = 0.0
    texture_factor: float = 1.0
    translation_m: Vec3 = (0.0, 0.0, 0.0)
    rotation_deg: Vec3 = (0.0, 0.0, 0.0)
    scale_error: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        require(self.max_edge_m > 0, "degrade.max_edge_m", "must be positive")
        require(0 <= self.holes < 1, "degrade.holes", f"must lie in [0, 1), got {self.holes}")
        require(self.hole_radius_m > 0, "degrade.hole_radius_m", "must be positive")
        require(self.vertex_noise_m >= 0, "degrade.vertex_noise_m", "must be >= 0")
        require(self.blur_m >= 0, "degrade.blur_m", "must be >= 0")
        require(self.texture_factor >= 1, "degrade.texture_factor", "must be >= 1")
        require(len(self.translation_m) == 3 and len(self.rotation_deg) == 3,
                "degrade.translation_m", "translation and rotation need three values each")
        require(self.scale_error > -1, "degrade.scale_error", "must be > -1")

    @property
    def local(self) -> bool:
        """Whether a degradation needs a subdivided mesh (holes, vertex noise)."""
        return self.holes > 0 or self.vertex_noise_m > 0


@dataclass(frozen=True)
class WorldConfig:
    """Which world to render and how to place it.

    Attributes:
        source: ``"default"`` for the procedural room, or a path to a mesh file (OBJ with MTL and
            textures or diffuse colours, PLY with vertex colours or textures, GLB/glTF), e.g. a
            Meshroom, COLMAP, OpenMVS or Kimera export (see ``docs/meshes.md``).
        seed: seed of the default room's textures (ignored for files).
        room_size: default room's inner size (length x, width y, height z) [m], centred on the
            world origin in x and y, floor at z = 0.
        texels_per_m: default room's floor texture resolution [texels/m] (walls: half of it).
        up: the mesh file's up axis, ``"z"`` or ``"y"`` (glTF by specification, Blender's and
            most apps' OBJ exports); ``"y"`` rotates the file by +90 deg about x,
            (x, y, z) -> (x, -z, y), before the similarity below (:mod:`~.placement`).
        scale: uniform scale applied to a mesh file's coordinates (e.g. a reconstruction's
            unknown scale) [m per file unit]; must be positive.
        rotation_deg: rotation of the file's coordinates, ZYX Euler [roll about x, pitch about y,
            yaw about z] [deg], R = Rz Ry Rx, applied after ``up``.
        translation: translation applied after scale and rotation [m, world frame]:
            p_world = R (scale U p_file) + translation, U the ``up`` rotation.
        matrix: instead of scale, rotation_deg and translation: a 4 x 4 similarity M (rows;
            or 16 numbers row by row), p_world = M U p_file in homogeneous coordinates. It must
            be a uniform positive scale times a rotation plus a translation, last row 0 0 0 1.
        max_texture_size: textures larger than this (either side) are downscaled [texels].
        warn_triangles: warn when a mesh has more triangles than this (the CPU rasteriser's cost
            grows with the triangle count; the renderer culls large meshes per view).
        style: the procedural room's surfaces (:data:`RoomStyle`): ``"mosaic"`` (the default
            room), or a texture-poor room of the same size and placement: ``"pitch"``,
            ``"concrete"``, ``"carpet"`` (ignored for files).
        mosaic: texture statistics of the default room's mosaics.
        degrade: imperfections applied to the placed world (holes, vertex noise, texture blur
            or lower resolution, misalignment; :mod:`tubeaug.vision.worlds.world`).
        lighting: the world's light sources (:mod:`tubeaug.vision.worlds.lights`), shaded by the
            renderer: a Lighting, or the name of one of
            :data:`~tubeaug.vision.worlds.lights.NAMED_LIGHTINGS`, made here for ``room_size``
            (the field then holds that Lighting, so a record of it is explicit); None (the
            default): unlit, every surface at its texture value.
    """

    source: str = "default"
    seed: int = 0
    room_size: Vec3 = (12.0, 8.0, 3.5)
    texels_per_m: float = 128.0
    up: Literal["z", "y"] = "z"
    scale: float = 1.0
    rotation_deg: Vec3 = (0.0, 0.0, 0.0)
    translation: Vec3 = (0.0, 0.0, 0.0)
    matrix: Matrix4 | tuple[float, ...] | None = None
    max_texture_size: int = 2048
    warn_triangles: int = 20_000
    style: RoomStyle = "mosaic"
    mosaic: MosaicConfig = field(default_factory=MosaicConfig)
    degrade: Degradation | None = None
    lighting: Lighting | str | None = None

    def __post_init__(self) -> None:
        require(isinstance(self.source, str) and self.source != "", "world.source",
                "must be 'default' or a path to a mesh file")
        require(len(self.room_size) == 3 and all(s > 0 for s in self.room_size),
                "world.room_size", f"must be three positive lengths [m], got {self.room_size}")
        require(self.texels_per_m > 0, "world.texels_per_m", "must be positive")
        require(bool(np.isfinite(self.scale)) and self.scale > 0, "world.scale",
                f"must be a positive finite number, got {self.scale}")
        require(len(self.rotation_deg) == 3 and bool(np.all(np.isfinite(self.rotation_deg))),
                "world.rotation_deg", "must be three finite angles [deg]")
        require(len(self.translation) == 3 and bool(np.all(np.isfinite(self.translation))),
                "world.translation", "must be three finite coordinates [m]")
        require(self.style in ROOM_STYLES, "world.style",
                f"must be one of {ROOM_STYLES}, got {self.style!r}")
        require(self.up in UP_AXES, "world.up", f"must be one of {UP_AXES}, got {self.up!r}")
        if self.matrix is not None:
            # YAML gives lists, the CLI 16 numbers: store 4 rows of 4 floats (hashable)
            object.__setattr__(self, "matrix", as_matrix4(self.matrix, "world.matrix"))
            similarity_parts(self.matrix, "world.matrix")
            others = {k: getattr(self, k) for k, v in (("scale", 1.0),
                                                        ("rotation_deg", (0.0, 0.0, 0.0)),
                                                        ("translation", (0.0, 0.0, 0.0)))
                      if tuple(np.atleast_1d(getattr(self, k))) != tuple(np.atleast_1d(v))}
            require(not others, "world.matrix",
                    "give either a matrix or scale/rotation_deg/translation, not both (also "
                    f"set: {', '.join(f'{k}={v}' for k, v in others.items())})")
        require(16 <= self.max_texture_size <= 16384, "world.max_texture_size",
                f"must lie in [16, 16384], got {self.max_texture_size}")
        require(self.warn_triangles > 0, "world.warn_triangles", "must be positive")
        if isinstance(self.lighting, str):
            object.__setattr__(self, "lighting", named_lighting(self.lighting, self.room_size))
        require(self.lighting is None or isinstance(self.lighting, Lighting), "world.lighting",
                f"must be a Lighting, a lighting's name or None, got "
                f"{type(self.lighting).__name__}")

    @property
    def light(self) -> Lighting | None:
        """``lighting`` as the Lighting it always is once made (a name was resolved)."""
        assert not isinstance(self.lighting, str)
        return self.lighting

    @property
    def is_default(self) -> bool:
        """Whether this is the procedural room (of any :attr:`style`)."""
        return self.source == "default"

    @property
    def similarity(self) -> np.ndarray:
        """M (4, 4): ``matrix``, or [scale R | translation] of the three separate fields."""
        if self.matrix is not None:
            return np.asarray(self.matrix, dtype=float)
        return similarity_matrix(self.scale, self.rotation_deg, self.translation)

    @property
    def file_to_world(self) -> np.ndarray:
        """The placement (4, 4) of a mesh file: p_world = M U p_file (``up``, then M)."""
        return file_to_world(self.up, self.similarity)


def frozen_array(a: np.ndarray | Sequence[float], dtype: npt.DTypeLike = float) -> np.ndarray:
    """A read-only copy of ``a`` as ``dtype`` (the arrays of frozen records stay frozen)."""
    out: np.ndarray = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class World:
    """A grayscale triangle mesh in the world frame.

    Attributes:
        vertices: (V, 3) float32 positions [m, world frame].
        faces: (F, 3) int32 vertex indices of triangles.
        uv: (V, 2) float32 texture coordinates, v = 0 at the bottom row of the image.
        layer: (V,) int32 texture index into ``textures`` per vertex, -1 for untextured.
        shade: (V,) float32 luminance factor in [0, 1] (vertex colour; 1 for pure texture).
        textures: luminance images (H, W) uint8, row 0 at the top.
        name: a description for messages and docs.
        lighting: its light sources (None: unlit), from :attr:`WorldConfig.lighting`.
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    layer: np.ndarray
    shade: np.ndarray
    textures: tuple[np.ndarray, ...]
    name: str = "world"
    lighting: Lighting | None = None

    def __post_init__(self) -> None:
        # Private read-only copies in the documented dtypes: a World may be shared (cached).
        for name, dtype in (("vertices", np.float32), ("faces", np.int32), ("uv", np.float32),
                            ("layer", np.int32), ("shade", np.float32)):
            object.__setattr__(self, name, frozen_array(getattr(self, name), dtype))
        object.__setattr__(self, "textures",
                           tuple(frozen_array(t, np.uint8) for t in self.textures))
        n = len(self.vertices)
        require(self.vertices.ndim == 2 and self.vertices.shape[1] == 3, "world.vertices",
                "must have shape (V, 3)")
        require(self.faces.ndim == 2 and self.faces.shape[1] == 3 and len(self.faces) > 0,
                "world.faces", "must have shape (F, 3) with F > 0")
        require(int(self.faces.min()) >= 0 and int(self.faces.max()) < n, "world.faces",
                "indices must refer to existing vertices")
        require(self.uv.shape == (n, 2) and self.layer.shape == (n,) and self.shade.shape == (n,),
                "world.uv", "uv (V, 2), layer (V,) and shade (V,) must match the vertices")
        require(int(self.layer.max()) < len(self.textures), "world.layer",
                "texture index out of range")
        for t in self.textures:
            require(t.ndim == 2 and t.size > 0, "world.textures",
                    "textures must be non-empty 2-D uint8 luminance images")

    @property
    def n_triangles(self) -> int:
        """Number of triangles."""
        return len(self.faces)

    @property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box (2, 3) [min; max] [m]."""
        return np.stack([self.vertices.min(0), self.vertices.max(0)])

    @property
    def face_areas(self) -> np.ndarray:
        """(F,) float64 triangle areas [m^2]."""
        t = self.vertices[self.faces].astype(float)
        return 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)


def concatenate(parts: list[World], name: str = "world") -> World:
    """One World holding all ``parts`` (textures are appended, indices shifted)."""
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    uvs: list[np.ndarray] = []
    layers: list[np.ndarray] = []
    shades: list[np.ndarray] = []
    textures: list[np.ndarray] = []
    offset = 0
    for p in parts:
        verts.append(p.vertices)
        faces.append(p.faces + offset)
        uvs.append(p.uv)
        layers.append(np.where(p.layer >= 0, p.layer + len(textures), -1))
        shades.append(p.shade)
        textures.extend(p.textures)
        offset += len(p.vertices)
    return World(np.concatenate(verts).astype(np.float32), np.concatenate(faces).astype(np.int32),
                 np.concatenate(uvs).astype(np.float32), np.concatenate(layers).astype(np.int32),
                 np.concatenate(shades).astype(np.float32), tuple(textures), name)


def textured_quad(origin: np.ndarray, edge_u: np.ndarray, edge_v: np.ndarray,
                  texture: np.ndarray) -> World:
    """A rectangle origin + a edge_u + b edge_v, (a, b) in [0, 1]^2, textured with uv = (a, b).

    The texture's bottom-left corner sits at ``origin``; ``edge_u`` runs along its rows (left to
    right) and ``edge_v`` up its columns (bottom to top).
    """
    o, eu, ev = (np.asarray(a, dtype=np.float32) for a in (origin, edge_u, edge_v))
    verts = np.stack([o, o + eu, o + eu + ev, o + ev])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    return World(verts, faces, uv, np.zeros(4, np.int32), np.ones(4, np.float32), (texture,),
                 "quad")
