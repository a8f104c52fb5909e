"""Light in the worlds: ambient light, suns, point and area lamps, openings and occluders.

A :class:`Lighting` is attached to a world (:attr:`tubeaug.vision.worlds.world.WorldConfig.
lighting`); the renderer shades every surface Lambertian with cast shadows
(:mod:`tubeaug.vision.render.shading`). ``None`` (the default) keeps the unlit renderer: every
surface shows its texture value, the images of the project's results.

Units. Irradiance is relative: a surface that receives a total irradiance E = 1 renders exactly
its unlit value (texture x vertex shade), so ``Lighting(ambient=1.0)`` reproduces the unlit
image. The grey level written is ``albedo * E`` in linear units, clipped to [0, 1] and rounded
to 8 bits by the renderer's target (no tone curve: a camera's response belongs to the camera).

* ambient: E = ``ambient`` on every surface, never shadowed (light scattered by the room).
* :class:`Sun`: a directional source (the sun or a bright sky patch through a window) of
  irradiance ``irradiance`` on a surface facing it: E = irradiance * max(cos theta, 0) * V,
  theta between the surface normal and ``direction`` (towards the sun), V in [0, 1] its
  visibility (shadow map).
* :class:`PointLamp`: radiant intensity ``intensity`` [irradiance x m^2]: E = I * g * cos
  theta / d^2 * V at distance d, g = 1 for an isotropic bulb, or max(cos phi, 0) for a
  Lambertian emitter with ``axis`` (phi between the axis and the ray to the surface).
* :class:`AreaLamp`: a Lambertian panel, emitted as ``samples`` x ``samples`` point lamps on a
  grid over the panel, each of intensity I / samples^2 along the panel's normal.
* :class:`Opening`: a rectangle of a wall or ceiling that lets the light through (a window,
  a skylight): its surfaces cast no shadow (the camera still sees them).
* :class:`Occluder`: a rectangle that casts shadows but is not seen by the camera (a tree
  outside the window, a blind, a canopy under the lamps).

Frames: world frame, z up, metres; the floor is the plane z = 0, and every light must lie
above it (a sun: above the horizon).

Deployment lighting families (:data:`FAMILIES`) map a base Lighting and a level to a changed
one: dimmed, a lamp off, a lamp added, the sun moved, a shadow over part of the room.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tubeaug.errors import ConfigError, require

Vec3 = tuple[float, float, float]
#: Most light sources after area lamps are expanded (the shader's uniform arrays).
MAX_SOURCES = 32


def _vec3(value: object, field: str) -> Vec3:
    """``value`` as three finite floats, or a ConfigError for ``field``."""
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be three numbers, got {value!r}") from None
    require(v.shape == (3,), field, f"must be three numbers, got {value!r}")
    require(bool(np.all(np.isfinite(v))), field, f"must be finite, got {tuple(v.tolist())}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _unit(value: object, field: str) -> Vec3:
    """``value`` as a unit vector, or a ConfigError for ``field`` (zero length included)."""
    v = np.asarray(_vec3(value, field))
    n = float(np.linalg.norm(v))
    require(n > 1e-9, field, "must not be a zero-length direction")
    u = v / n
    return (float(u[0]), float(u[1]), float(u[2]))


def _intensity(value: float, field: str) -> float:
    require(isinstance(value, int | float) and math.isfinite(value) and value >= 0, field,
            f"must be a finite number >= 0, got {value!r}")
    return float(value)


def _above_floor(point: Vec3, field: str) -> None:
    require(point[2] > 0.0, field, f"lies below the floor (z = {point[2]:g} m; the floor is "
                                   "z = 0 and every light must be above it)")


@dataclass(frozen=True)
class Sun:
    """A directional source: parallel light from ``direction``.

    Attributes:
        direction: direction towards the sun, world frame (normalised here); z > 0 (above the
            horizon).
        irradiance: irradiance on a surface facing the sun [relative, see the module].
        shadows: whether it casts shadows (a shadow map).
        name: a name the families and messages use.
    """

    direction: Vec3 = (0.0, 0.0, 1.0)
    irradiance: float = 1.0
    shadows: bool = True
    name: str = "sun"

    def __post_init__(self) -> None:
        d = _unit(self.direction, "lighting.sun.direction")
        object.__setattr__(self, "direction", d)
        require(d[2] > 1e-6, "lighting.sun.direction",
                f"points below the horizon (z = {d[2]:g}): the sun would light the floor from "
                "below")
        object.__setattr__(self, "irradiance",
                           _intensity(self.irradiance, "lighting.sun.irradiance"))

    @staticmethod
    def at(zenith_deg: float, azimuth_deg: float, irradiance: float = 1.0,
           shadows: bool = True, name: str = "sun") -> Sun:
        """A sun at ``zenith_deg`` from the vertical, ``azimuth_deg`` anticlockwise from +x."""
        z, a = math.radians(zenith_deg), math.radians(azimuth_deg)
        return Sun((math.sin(z) * math.cos(a), math.sin(z) * math.sin(a), math.cos(z)),
                   irradiance, shadows, name)

    @property
    def zenith_deg(self) -> float:
        """Angle between the vertical and the direction towards the sun [deg]."""
        return math.degrees(math.acos(max(-1.0, min(1.0, self.direction[2]))))

    @property
    def azimuth_deg(self) -> float:
        """Azimuth of the direction towards the sun, anticlockwise from +x [deg]."""
        return math.degrees(math.atan2(self.direction[1], self.direction[0]))


@dataclass(frozen=True)
class PointLamp:
    """A point source.

    Attributes:
        position: position [m, world frame], above the floor (z > 0).
        intensity: radiant intensity along its axis (isotropic: in every direction)
            [relative irradiance x m^2]: it gives E = intensity / d^2 at normal incidence.
        axis: None for an isotropic bulb; a direction (normalised here) for a Lambertian
            emitter (a ceiling downlight: (0, 0, -1)) whose intensity falls as cos phi.
        shadows: whether it casts shadows (six shadow-map faces).
        name: a name the families and messages use.
    """

    position: Vec3 = (0.0, 0.0, 3.0)
    intensity: float = 1.0
    axis: Vec3 | None = None
    shadows: bool = True
    name: str = "lamp"

    def __post_init__(self) -> None:
        p = _vec3(self.position, "lighting.lamp.position")
        object.__setattr__(self, "position", p)
        _above_floor(p, "lighting.lamp.position")
        object.__setattr__(self, "intensity",
                           _intensity(self.intensity, "lighting.lamp.intensity"))
        if self.axis is not None:
            object.__setattr__(self, "axis", _unit(self.axis, "lighting.lamp.axis"))


@dataclass(frozen=True)
class AreaLamp:
    """A rectangular Lambertian panel centre + a edge_u + b edge_v, (a, b) in [-1/2, 1/2]^2.

    It emits on the side of its normal n = edge_u x edge_v / |edge_u x edge_v| (for a ceiling
    panel facing down, give edge_u = (sx, 0, 0), edge_v = (0, -sy, 0)), as ``samples`` x
    ``samples`` point lamps on the cell centres of a grid over the panel, each with axis n and
    intensity ``intensity`` / samples^2.

    Attributes:
        centre: panel centre [m, world frame].
        edge_u: first edge [m].
        edge_v: second edge [m].
        intensity: total radiant intensity along the normal [relative irradiance x m^2].
        samples: point samples per side (>= 1).
        shadows: whether its samples cast shadows.
        name: a name the families and messages use.
    """

    centre: Vec3 = (0.0, 0.0, 3.0)
    edge_u: Vec3 = (1.0, 0.0, 0.0)
    edge_v: Vec3 = (0.0, -1.0, 0.0)
    intensity: float = 1.0
    samples: int = 2
    shadows: bool = True
    name: str = "panel"

    def __post_init__(self) -> None:
        for f in ("centre", "edge_u", "edge_v"):
            object.__setattr__(self, f, _vec3(getattr(self, f), f"lighting.area_lamp.{f}"))
        normal = np.cross(self.edge_u, self.edge_v)
        require(float(np.linalg.norm(normal)) > 1e-9, "lighting.area_lamp.edge_u",
                "edge_u and edge_v must span a rectangle (a zero-length normal)")
        for p in self.corners:
            _above_floor(p, "lighting.area_lamp.centre")
        object.__setattr__(self, "intensity",
                           _intensity(self.intensity, "lighting.area_lamp.intensity"))
        require(isinstance(self.samples, int) and 1 <= self.samples <= 4,
                "lighting.area_lamp.samples", f"must be an integer in [1, 4], got {self.samples}")

    @property
    def normal(self) -> Vec3:
        """The emitting side's unit normal."""
        return _unit(np.cross(self.edge_u, self.edge_v), "lighting.area_lamp.edge_u")

    @property
    def corners(self) -> list[Vec3]:
        """The four corners [m]."""
        c, u, v = (np.asarray(a) for a in (self.centre, self.edge_u, self.edge_v))
        return [_vec3(c + a * u + b * v, "lighting.area_lamp.centre")
                for a, b in ((-.5, -.5), (.5, -.5), (.5, .5), (-.5, .5))]

    def point_lamps(self) -> list[PointLamp]:
        """The samples x samples point lamps that stand for the panel."""
        n = self.samples
        c, u, v = (np.asarray(a) for a in (self.centre, self.edge_u, self.edge_v))
        ticks = (np.arange(n) + 0.5) / n - 0.5
        return [PointLamp(_vec3(c + a * u + b * v, "lighting.area_lamp.centre"),
                          self.intensity / n ** 2, self.normal, self.shadows,
                          f"{self.name}[{i}]")
                for i, (a, b) in enumerate((a, b) for a in ticks for b in ticks)]


@dataclass(frozen=True)
class Opening:
    """A rectangle origin + a edge_u + b edge_v, (a, b) in [0, 1]^2, that lets light through.

    The surfaces inside it (within ``thickness_m`` of its plane) cast no shadow: a window in a
    wall, a skylight in the ceiling. The camera still sees them (as glass would show the
    texture behind it, the room's own texture stands for it).

    Attributes:
        origin: a corner [m, world frame].
        edge_u: first edge [m].
        edge_v: second edge [m].
        thickness_m: half-thickness of the slab around the plane treated as open [m].
        name: a name for messages.
    """

    origin: Vec3 = (0.0, 0.0, 0.0)
    edge_u: Vec3 = (1.0, 0.0, 0.0)
    edge_v: Vec3 = (0.0, 0.0, 1.0)
    thickness_m: float = 0.01
    name: str = "window"

    def __post_init__(self) -> None:
        for f in ("origin", "edge_u", "edge_v"):
            object.__setattr__(self, f, _vec3(getattr(self, f), f"lighting.opening.{f}"))
        require(float(np.linalg.norm(np.cross(self.edge_u, self.edge_v))) > 1e-9,
                "lighting.opening.edge_u", "edge_u and edge_v must span a rectangle")
        require(math.isfinite(self.thickness_m) and self.thickness_m > 0,
                "lighting.opening.thickness_m", "must be a positive length [m]")


@dataclass(frozen=True)
class Occluder:
    """A rectangle origin + a edge_u + b edge_v that casts shadows and is invisible to the camera.

    Attributes:
        origin: a corner [m, world frame].
        edge_u: first edge [m].
        edge_v: second edge [m].
        name: a name for messages.
    """

    origin: Vec3 = (0.0, 0.0, 1.0)
    edge_u: Vec3 = (1.0, 0.0, 0.0)
    edge_v: Vec3 = (0.0, 1.0, 0.0)
    name: str = "occluder"

    def __post_init__(self) -> None:
        for f in ("origin", "edge_u", "edge_v"):
            object.__setattr__(self, f, _vec3(getattr(self, f), f"lighting.occluder.{f}"))
        require(float(np.linalg.norm(np.cross(self.edge_u, self.edge_v))) > 1e-9,
                "lighting.occluder.edge_u", "edge_u and edge_v must span a rectangle")

    def triangles(self) -> np.ndarray:
        """Its two triangles (2, 3, 3) [m]."""
        o, u, v = (np.asarray(a, dtype=float) for a in (self.origin, self.edge_u, self.edge_v))
        q = np.stack([o, o + u, o + u + v, o + v])
        return np.stack([q[[0, 1, 2]], q[[0, 2, 3]]])


@dataclass(frozen=True)
class Lighting:
    """The light of a world: ambient, suns, lamps, openings and occluders.

    Attributes:
        ambient: ambient irradiance, on every surface, unshadowed [relative].
        suns: directional sources.
        lamps: point lamps.
        area_lamps: rectangular panels (expanded into point lamps).
        openings: rectangles that let light through (their surfaces cast no shadow).
        occluders: shadow-casting rectangles the camera does not see.
        shadow_map_px: side of a sun's shadow map [texels]; a lamp's six cube faces use half
            of it each.
        pcf: percentage-closer filtering radius [texels] (0: hard shadows; 1: a 3 x 3 kernel).
        name: a description for messages and docs.
    """

    ambient: float = 0.0
    suns: tuple[Sun, ...] = ()
    lamps: tuple[PointLamp, ...] = ()
    area_lamps: tuple[AreaLamp, ...] = ()
    openings: tuple[Opening, ...] = ()
    occluders: tuple[Occluder, ...] = ()
    shadow_map_px: int = 1024
    pcf: int = 0
    name: str = "lighting"

    def __post_init__(self) -> None:
        object.__setattr__(self, "ambient", _intensity(self.ambient, "lighting.ambient"))
        for f, cls in (("suns", Sun), ("lamps", PointLamp), ("area_lamps", AreaLamp),
                       ("openings", Opening), ("occluders", Occluder)):
            items = tuple(getattr(self, f))
            object.__setattr__(self, f, items)
            for i, item in enumerate(items):
                require(isinstance(item, cls), f"lighting.{f}[{i}]",
                        f"must be a {cls.__name__}, got {type(item).__name__}")
        names = [s.name for s in self.suns] + [lamp.name for lamp in self.lamps] + [
            a.name for a in self.area_lamps]
        dup = sorted({n for n in names if names.count(n) > 1})
        require(not dup, "lighting.name", f"light names must be unique, repeated: {dup}")
        require(isinstance(self.shadow_map_px, int) and 16 <= self.shadow_map_px <= 4096,
                "lighting.shadow_map_px", f"must be an integer in [16, 4096], got "
                                          f"{self.shadow_map_px}")
        require(isinstance(self.pcf, int) and 0 <= self.pcf <= 3, "lighting.pcf",
                f"must be an integer in [0, 3], got {self.pcf}")
        n = len(self.suns) + len(self.point_lamps())
        require(n <= MAX_SOURCES, "lighting.lamps",
                f"at most {MAX_SOURCES} sources (area lamps count their samples), got {n}")

    def point_lamps(self) -> list[PointLamp]:
        """The lamps, then every area lamp's samples."""
        out = list(self.lamps)
        for a in self.area_lamps:
            out.extend(a.point_lamps())
        return out

    @property
    def n_shadow_maps(self) -> int:
        """Shadow-map tiles drawn: one per shadowing sun, six per shadowing point sample."""
        return (sum(s.shadows for s in self.suns)
                + 6 * sum(p.shadows for p in self.point_lamps()))

    def scaled(self, factor: float) -> Lighting:
        """Every intensity (ambient included) times ``factor`` >= 0."""
        factor = _intensity(factor, "lighting.factor")
        return dataclasses.replace(
            self, ambient=self.ambient * factor,
            suns=tuple(dataclasses.replace(s, irradiance=s.irradiance * factor)
                       for s in self.suns),
            lamps=tuple(dataclasses.replace(p, intensity=p.intensity * factor)
                        for p in self.lamps),
            area_lamps=tuple(dataclasses.replace(a, intensity=a.intensity * factor)
                             for a in self.area_lamps))


# --- the default room's example lighting ------------------------------------------------------

def lamps_and_window(room_size: Vec3 = (12.0, 8.0, 3.5)) -> Lighting:
    """A non-uniform lighting of the default room: weak ambient light, four ceiling downlights
    and a low sun through a window in the wall x = +L/2 that lights a patch of the floor.

    Not the default of any world (the project's results are rendered unlit).

    Args:
        room_size: the room's inner size (L, W, H) [m], as :attr:`WorldConfig.room_size`.
    """
    length, width, height = (float(s) for s in room_size)
    z = height - 0.2
    lamps = tuple(PointLamp((sx * length / 4, sy * width / 4, z), 0.9 * z * z, (0.0, 0.0, -1.0),
                            name=f"downlight {k}")
                  for k, (sx, sy) in enumerate(((-1, -1), (-1, 1), (1, -1), (1, 1))))
    window = Opening((length / 2, -width / 8, 0.35 * height), (0.0, width / 4, 0.0),
                     (0.0, 0.0, 0.45 * height), name="window x+")
    return Lighting(ambient=0.3, suns=(Sun.at(50.0, 0.0, 0.8, name="sun"),), lamps=lamps,
                    openings=(window,), name="lamps_and_window")


#: Lightings available by name: name -> function of the room size (L, W, H) [m].
NAMED_LIGHTINGS: dict[str, Callable[[Vec3], Lighting]] = {"lamps_and_window": lamps_and_window}


def named_lighting(name: str, room_size: Vec3 = (12.0, 8.0, 3.5)) -> Lighting:
    """The lighting ``name`` of :data:`NAMED_LIGHTINGS` for a room of ``room_size`` [m]."""
    require(name in NAMED_LIGHTINGS, "world.lighting",
            f"unknown lighting {name!r}; known: {', '.join(sorted(NAMED_LIGHTINGS))}")
    return NAMED_LIGHTINGS[name](room_size)


# --- deployment lighting families ---------------------------------------------------------------

def dimmed(base: Lighting, level: int) -> Lighting:
    """Every source and the ambient light at 70 % (level 1) or 40 % (level 2)."""
    return base.scaled(_level(DIM_FACTORS, level, "dimmed"))


DIM_FACTORS = (0.7, 0.4)


def lamp_off(base: Lighting, level: int) -> Lighting:
    """The first ``level`` lamps (point lamps, then area lamps, in order) switched off."""
    _level((1, 2), level, "lamp_off")
    lamps, areas = list(base.lamps), list(base.area_lamps)
    require(len(lamps) + len(areas) >= level, "lighting.family.lamp_off",
            f"level {level} needs {level} lamps, the base has {len(lamps) + len(areas)}")
    for _ in range(level):
        if lamps:
            lamps.pop(0)
        else:
            areas.pop(0)
    return dataclasses.replace(base, lamps=tuple(lamps), area_lamps=tuple(areas))


#: Positions of the lamps added by :func:`lamp_added` as fractions of (L/2, W/2, H).
ADDED_LAMPS = ((0.0, 0.0, 0.6), (-0.6, 0.5, 0.4))


def lamp_added(base: Lighting, level: int, room_size: Vec3 = (12.0, 8.0, 3.5)) -> Lighting:
    """``level`` isotropic lamps added (a floor lamp mid-room, then one near a corner), each
    giving 0.5 irradiance 1 m away from it, at :data:`ADDED_LAMPS` (fractions of the room)."""
    _level((1, 2), level, "lamp_added")
    length, width, height = room_size
    new = tuple(PointLamp((fx * length / 2, fy * width / 2, fz * height), 0.5,
                          name=f"added lamp {k}")
                for k, (fx, fy, fz) in enumerate(ADDED_LAMPS[:level]))
    return dataclasses.replace(base, lamps=base.lamps + new)


def sun_moved(base: Lighting, level: int) -> Lighting:
    """Every sun turned by 20 deg (level 1) or 40 deg (level 2) in azimuth and 10 or 20 deg
    towards the horizon (a later time of day)."""
    step = _level((1, 2), level, "sun_moved")
    require(bool(base.suns), "lighting.family.sun_moved", "the base has no sun")
    suns = tuple(Sun.at(min(s.zenith_deg + 10.0 * step, 85.0), s.azimuth_deg + 20.0 * step,
                        s.irradiance, s.shadows, s.name) for s in base.suns)
    return dataclasses.replace(base, suns=suns)


def shadow_over(base: Lighting, level: int, room_size: Vec3 = (12.0, 8.0, 3.5)) -> Lighting:
    """An invisible canopy just below the lowest light that shades the part x < x_cut of the
    room: a quarter of its length (level 1) or half (level 2)."""
    fraction = _level((0.25, 0.5), level, "shadow_over")
    length, width, height = room_size
    tops = [s.position[2] for s in base.point_lamps()] + [height]
    z = 0.9 * min(tops)
    margin = 2.0 * length  # out past the walls, so that it also blocks low suns
    x_cut = -length / 2 + fraction * length
    canopy = Occluder((x_cut - 2 * margin, -width / 2 - margin, z), (2 * margin, 0.0, 0.0),
                      (0.0, width + 2 * margin, 0.0), name=f"canopy x < {x_cut:g}")
    return dataclasses.replace(base, occluders=base.occluders + (canopy,))


def _level(values: tuple, level: int, family: str) -> float:
    require(isinstance(level, int) and 1 <= level <= len(values), f"lighting.family.{family}",
            f"level must be an integer in [1, {len(values)}], got {level!r}")
    return float(values[level - 1])


#: The deployment lighting families: name -> (base, level) -> Lighting, levels 1 and 2.
FAMILIES: dict[str, Callable[[Lighting, int], Lighting]] = {
    "dimmed": dimmed, "lamp_off": lamp_off, "lamp_added": lamp_added,
    "sun_moved": sun_moved, "shadow_over": shadow_over}
LEVELS = (1, 2)


def family_lighting(family: str, base: Lighting, level: int,
                    room_size: Vec3 = (12.0, 8.0, 3.5)) -> Lighting:
    """``FAMILIES[family](base, level)``, in a room of ``room_size`` [m] for the families that
    place their lights by the room (lamp_added, shadow_over)."""
    require(family in FAMILIES, "lighting.family",
            f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    if family == "lamp_added":
        return lamp_added(base, level, room_size)
    if family == "shadow_over":
        return shadow_over(base, level, room_size)
    return FAMILIES[family](base, level)
