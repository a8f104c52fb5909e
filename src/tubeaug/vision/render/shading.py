"""Lambertian shading with cast shadows for a lit World (:mod:`tubeaug.vision.worlds.lights`).

Design. Lights and world are fixed for the life of a renderer, and Lambertian shading does not
depend on the viewer, so every shadow map is drawn once, when the renderer is made, and the
light is then baked into the textures (:meth:`Shading.bake`): every mipmap level of every
texture is drawn at its texture coordinates, each texel writing its texture value times E of
both sides of its surface (the same :data:`IRRADIANCE_FUNCTIONS` as the per-fragment path,
evaluated at the texel's world position), clipped and rounded to 8 bits; a view then samples one
texture as the unlit renderer does (layer 2 k or 2 k + 1 by the side it sees), so lit views cost
what unlit ones do (``docs/lighting.md``). Baking each level from GL's own mipmap of the texture
keeps the filtered result within a grey level or so of the per-fragment path's (an 8-bit chain
built from the baked level 0 would drift up by a grey level at 64 x 64). The bake needs a unique
parametrisation: a world with an untextured triangle, UVs outside [0, 1] (tiling) or two
triangles on one texel is shaded per fragment instead, and so is every world with
``Renderer(light_map=False)``: a few multiply-adds and one shadow-map fetch per light per
fragment ((2 pcf + 1)^2 with PCF), 4-6 times an unlit view's cost on llvmpipe.

Shadow maps. One float (R32F) atlas holds every map: a sun's is an orthographic view along its
rays over the whole world (``Lighting.shadow_map_px`` texels a side); a lamp's are the six
90-degree faces of a cube around it (half that size each). A map stores the light's own
distance of the nearest surface: d = <p, -direction> for a sun, |p - lamp| for a lamp; a
fragment at distance d_f is lit where d_f <= d + bias, the bias growing with the texel's
footprint and the grazing angle. Surfaces inside a lighting's openings are left out of the
maps, and its occluders are drawn only into them.

Radiance. The fragment writes ``albedo * E`` (albedo: texture x vertex shade; E: ambient plus
each source's irradiance, linear, summed): the R8 target clips it to [0, 1] and rounds it to
8 bits; there is no tone curve. Baked, the texel clips before the view filters it and the
vertex shade multiplies after the clip. Normals are the triangles' own (flat), turned towards the
viewer, so surfaces are lit on the side the camera sees whatever a mesh file's winding.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.vision.worlds.lights import Lighting, PointLamp
from tubeaug.vision.worlds.world import World

if TYPE_CHECKING:
    import moderngl

#: Atlas width cap [texels] (tiles wrap onto new rows beyond it).
ATLAS_WIDTH = 8192
#: Near plane of a lamp's cube faces [m].
LAMP_NEAR_M = 0.005
_FAR = 3.0e38

#: The six cube faces of a lamp: (axis, up) in the world frame, in the order the shader's
#: face index (major axis of p - lamp: +x, -x, +y, -y, +z, -z) expects.
CUBE_FACES = (((1, 0, 0), (0, 0, 1)), ((-1, 0, 0), (0, 0, 1)), ((0, 1, 0), (0, 0, 1)),
              ((0, -1, 0), (0, 0, 1)), ((0, 0, 1), (0, 1, 0)), ((0, 0, -1), (0, 1, 0)))

def vertex_shader(lit: bool) -> str:
    """The vertex shader of a world's triangles, to follow a ``#version`` and ``#define`` head
    (INSTANCED: a clip matrix per instance, else the ``mvp`` uniform; LAYERED: the view written
    into ``gl_Layer``); it passes on uv, texture layer and shade, and where ``lit`` also the
    world position and the triangle's normal that :data:`LIT_FRAGMENT_SHADER` shades with."""
    normal_in = "in vec3 in_normal;\n" if lit else ""
    lit_out = "out vec3 v_pos;\nflat out vec3 v_normal;\n" if lit else ""
    lit_set = "    v_pos = in_pos;\n    v_normal = in_normal;\n" if lit else ""
    return f"""
in vec3 in_pos;
in vec2 in_uv;
in int in_layer;
in float in_shade;
{normal_in}#ifdef INSTANCED
in mat4 in_mvp;
#define MVP in_mvp
#else
uniform mat4 mvp;
uniform int layer;
#define MVP mvp
#endif
out vec2 v_uv;
flat out int v_layer;
out float v_shade;
{lit_out}void main() {{
    gl_Position = MVP * vec4(in_pos, 1.0);
#ifdef LAYERED
#ifdef INSTANCED
    gl_Layer = gl_InstanceID;
#else
    gl_Layer = layer;
#endif
#endif
    v_uv = in_uv;
    v_layer = in_layer;
    v_shade = in_shade;
{lit_set}}}
"""


LIT_VERTEX_SHADER = vertex_shader(lit=True)

#: The light sources' uniforms and ``float irradiance(vec3 n, vec3 p)``: E at the world point p
#: [m] of a surface with unit normal n (ambient, then every source with its shadow map).
IRRADIANCE_FUNCTIONS = """
uniform sampler2D shadow_atlas;
uniform float ambient;
#if N_SUNS > 0
uniform vec3 sun_dir[N_SUNS];
uniform float sun_e[N_SUNS];
uniform int sun_tile[N_SUNS];
#endif
#if N_LAMPS > 0
uniform vec3 lamp_pos[N_LAMPS];
uniform float lamp_i[N_LAMPS];
uniform vec3 lamp_axis[N_LAMPS];
uniform int lamp_tile[N_LAMPS];
#endif
#if N_TILES > 0
uniform mat4 tile_mvp[N_TILES];
uniform ivec3 tile_rect[N_TILES];
uniform float tile_texel[N_TILES];

float visibility(int k, vec3 p, float dist, float c) {
    vec4 q = tile_mvp[k] * vec4(p, 1.0);
    vec2 uv = (q.xy / q.w) * 0.5 + 0.5;
    int size = tile_rect[k].z;
    ivec2 t = clamp(ivec2(floor(uv * float(size))), ivec2(0), ivec2(size - 1));
    float texel = tile_texel[k] * (tile_texel[k] < 0.0 ? -dist : 1.0);
    float tan_g = min(sqrt(max(1.0 - c * c, 0.0)) / max(c, 1e-3), 8.0);
    float bias = texel * (1.0 + float(PCF)) * (1.5 + 1.5 * tan_g);
    float lit = 0.0;
    for (int dy = -PCF; dy <= PCF; ++dy) {
        for (int dx = -PCF; dx <= PCF; ++dx) {
            ivec2 s = clamp(t + ivec2(dx, dy), ivec2(0), ivec2(size - 1));
            float stored = texelFetch(shadow_atlas, tile_rect[k].xy + s, 0).r;
            lit += dist <= stored + bias ? 1.0 : 0.0;
        }
    }
    return lit / float((2 * PCF + 1) * (2 * PCF + 1));
}
#endif

float irradiance(vec3 n, vec3 p) {
    float e = ambient;
#if N_SUNS > 0
    for (int i = 0; i < N_SUNS; ++i) {
        float c = dot(n, sun_dir[i]);
        if (c > 0.0) {
            float vis = 1.0;
#if N_TILES > 0
            if (sun_tile[i] >= 0) vis = visibility(sun_tile[i], p, -dot(p, sun_dir[i]), c);
#endif
            e += sun_e[i] * c * vis;
        }
    }
#endif
#if N_LAMPS > 0
    for (int i = 0; i < N_LAMPS; ++i) {
        vec3 d = lamp_pos[i] - p;
        float r2 = dot(d, d);
        float r = sqrt(r2);
        vec3 l = d / r;
        float c = dot(n, l);
        if (c > 0.0) {
            float g = dot(lamp_axis[i], lamp_axis[i]) > 0.0 ? max(-dot(l, lamp_axis[i]), 0.0) : 1.0;
            float vis = 1.0;
#if N_TILES > 0
            if (lamp_tile[i] >= 0 && g > 0.0) {
                vec3 a = abs(d);
                int face = a.x >= a.y && a.x >= a.z ? (d.x < 0.0 ? 0 : 1)
                         : (a.y >= a.z ? (d.y < 0.0 ? 2 : 3) : (d.z < 0.0 ? 4 : 5));
                vis = visibility(lamp_tile[i] + face, p, r, c);
            }
#endif
            e += lamp_i[i] * g * c / r2 * vis;
        }
    }
#endif
    return e;
}
"""

#: The lit fragment shader (after a ``#version`` and the :attr:`Shading.defines` head). With
#: LIGHT_MAP, ``tex`` holds the baked radiance of both sides of every texture (layer 2 k: the side
#: a view sees where gl_FrontFacing, 2 k + 1: the other) and the sources are not evaluated.
LIT_FRAGMENT_SHADER = IRRADIANCE_FUNCTIONS + """
uniform sampler2DArray tex;
in vec2 v_uv;
flat in int v_layer;
in float v_shade;
in vec3 v_pos;
flat in vec3 v_normal;
out float f_lum;
void main() {
#ifdef LIGHT_MAP
    f_lum = texture(tex, vec3(v_uv, float(2 * v_layer + (gl_FrontFacing ? 0 : 1)))).r * v_shade;
#else
    // Sampled outside the branch so that the mipmap level's derivatives are defined.
    float t = texture(tex, vec3(v_uv, float(max(v_layer, 0)))).r;
    float albedo = (v_layer < 0 ? 1.0 : t) * v_shade;
    // Towards the viewer: the clip matrices mirror the image's y, so the viewer sees the
    // side of a triangle whose winding is clockwise in the window (not gl_FrontFacing).
    f_lum = albedo * irradiance(gl_FrontFacing ? -v_normal : v_normal, v_pos);
#endif
}
"""

#: The bake of one texture: the world's triangles drawn at their texture coordinates into a
#: target of the texture's size, each texel writing its texture value times E of both sides
#: (r: the side gl_FrontFacing shows in a view, g: the other; the 8-bit target clips and rounds
#: them as a view's target does) and 1/255 in b, added up (it counts the triangles on a texel).
BAKE_VERTEX_SHADER = """
#version 330
in vec3 in_pos;
in vec2 in_uv;
in int in_layer;
in vec3 in_normal;
uniform int layer;
out vec3 v_pos;
flat out vec3 v_normal;
flat out int v_keep;
void main() {
    gl_Position = vec4(in_uv * 2.0 - 1.0, 0.0, 1.0);
    v_pos = in_pos;
    v_normal = in_normal;
    v_keep = in_layer == layer ? 1 : 0;
}
"""

BAKE_FRAGMENT_SHADER = IRRADIANCE_FUNCTIONS + """
uniform sampler2DArray tex;
uniform int layer;
uniform int level;
in vec3 v_pos;
flat in vec3 v_normal;
flat in int v_keep;
out vec4 f_lum;
void main() {
    if (v_keep == 0) discard;
    float t = texelFetch(tex, ivec3(ivec2(gl_FragCoord.xy), layer), level).r;
    f_lum = vec4(t * irradiance(-v_normal, v_pos), t * irradiance(v_normal, v_pos),
                 1.0 / 255.0, 0.0);
}
"""

SHADOW_VERTEX_SHADER = """
#version 330
in vec3 in_pos;
uniform mat4 mvp;
out vec3 v_pos;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_pos = in_pos;
}
"""

SHADOW_FRAGMENT_SHADER = """
#version 330
uniform vec3 light;     // a sun: its direction (towards it); a lamp: its position
uniform int is_sun;
#if N_OPEN > 0
uniform vec3 open_o[N_OPEN];
uniform vec3 open_u[N_OPEN];
uniform vec3 open_v[N_OPEN];
uniform float open_t[N_OPEN];
#endif
in vec3 v_pos;
out float f_dist;
void main() {
#if N_OPEN > 0
    for (int i = 0; i < N_OPEN; ++i) {
        vec3 q = v_pos - open_o[i];
        vec3 nrm = normalize(cross(open_u[i], open_v[i]));
        float a = dot(q, open_u[i]) / dot(open_u[i], open_u[i]);
        float b = dot(q, open_v[i]) / dot(open_v[i], open_v[i]);
        if (abs(dot(q, nrm)) <= open_t[i] && a >= 0.0 && a <= 1.0 && b >= 0.0 && b <= 1.0)
            discard;
    }
#endif
    f_dist = is_sun == 1 ? -dot(v_pos, light) : length(v_pos - light);
}
"""


def lit_vertices(world: World, faces: np.ndarray) -> np.ndarray:
    """One vertex per triangle corner with the triangle's unit normal (winding order).

    Args:
        world: the world.
        faces: (F, 3) vertex indices, in drawing order.

    Returns:
        A structured array (3F,) of fields p (3 f4), uv (2 f4), layer (i4), shade (f4),
        normal (3 f4); triangle k is vertices 3k, 3k + 1, 3k + 2.
    """
    idx = np.asarray(faces, dtype=np.int64).reshape(-1)
    tri = world.vertices[faces].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    out = np.zeros(len(idx), dtype=[("p", "f4", 3), ("uv", "f4", 2), ("layer", "i4"),
                                    ("shade", "f4"), ("normal", "f4", 3)])
    out["p"], out["uv"] = world.vertices[idx], world.uv[idx]
    out["layer"], out["shade"] = world.layer[idx], world.shade[idx]
    out["normal"] = np.repeat(n, 3, axis=0)
    return out


def _frame(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rows (right, up, -forward) of a right-handed GL view frame looking along ``forward``."""
    f = forward / np.linalg.norm(forward)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-6:
        r = np.cross(f, np.array([1.0, 0.0, 0.0]))
        if np.linalg.norm(r) < 1e-6:
            r = np.cross(f, np.array([0.0, 1.0, 0.0]))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    return np.stack([r, u, -f])


def sun_matrix(direction: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, float]:
    """Orthographic clip matrix (4, 4) along a sun's rays over ``points`` (N, 3) [m], and the
    world size of one unit of its normalised device square [m] (texel size x size / 2)."""
    rot = _frame(-np.asarray(direction, float), np.array([0.0, 0.0, 1.0]))
    q = points @ rot.T
    lo, hi = q.min(0), q.max(0)
    pad = 1e-3 + 1e-3 * float(np.max(hi - lo))
    lo, hi = lo - pad, hi + pad
    c = (lo + hi) / 2
    half = float(max(hi[0] - lo[0], hi[1] - lo[1])) / 2  # square texels
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = -c  # c: the centre in the light frame
    # eye z = -<p - c, forward>: the surface nearest the sun has the largest eye z and the
    # smallest depth
    s = np.diag([1 / half, 1 / half, -2 / (hi[2] - lo[2]), 1.0])
    return s @ m, half


def cube_matrices(position: np.ndarray, far: float) -> list[np.ndarray]:
    """The six 90-degree perspective clip matrices (4, 4) of a lamp at ``position`` [m]."""
    n, f = LAMP_NEAR_M, far
    proj = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0],
                     [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)], [0, 0, -1.0, 0]])
    out = []
    for axis, up in CUBE_FACES:
        rot = _frame(np.asarray(axis, float), np.asarray(up, float))
        m = np.eye(4)
        m[:3, :3] = rot
        m[:3, 3] = -rot @ np.asarray(position, float)
        out.append(proj @ m)
    return out


@dataclass
class _Tile:
    mvp: np.ndarray
    size: int
    texel: float  # sun: [m]; lamp: -(texel per metre of distance), negative marks a lamp
    light: tuple[float, float, float]
    is_sun: bool
    x: int = 0
    y: int = 0


class Shading:
    """The uniforms and the shadow atlas of one Lighting in one GL context.

    Args:
        ctx: the renderer's context (current).
        world: the lit world (``world.lighting`` is not None).
        faces: the world's faces in drawing order (F, 3).
    """

    def __init__(self, ctx: moderngl.Context, world: World, faces: np.ndarray) -> None:
        assert world.lighting is not None
        self.lighting: Lighting = world.lighting
        lt = self.lighting
        self.lamps: list[PointLamp] = lt.point_lamps()
        self.vertices = lit_vertices(world, faces)
        geometry = self.vertices["p"].astype(np.float64)
        occluders = [o.triangles().reshape(-1, 3) for o in lt.occluders]
        shadow_pts = np.concatenate([geometry, *occluders]) if occluders else geometry
        diag = float(np.linalg.norm(shadow_pts.max(0) - shadow_pts.min(0)))
        self.tiles: list[_Tile] = []
        self.sun_tile: list[int] = []
        for s in lt.suns:
            self.sun_tile.append(len(self.tiles) if s.shadows else -1)
            if s.shadows:
                mvp, half = sun_matrix(np.asarray(s.direction), shadow_pts)
                size = lt.shadow_map_px
                self.tiles.append(_Tile(mvp, size, 2 * half / size, s.direction, True))
        self.lamp_tile: list[int] = []
        for p in self.lamps:
            self.lamp_tile.append(len(self.tiles) if p.shadows else -1)
            if p.shadows:
                size = max(8, lt.shadow_map_px // 2)
                # a cube face's texel at distance r spans up to 2 x (2 r / size) (its corners)
                for mvp in cube_matrices(np.asarray(p.position), 2 * diag + 1.0):
                    self.tiles.append(_Tile(mvp, size, -4.0 / size, p.position, False))
        self.atlas: moderngl.Texture | None = None
        if self.tiles:
            self.atlas = self._draw_maps(ctx, shadow_pts.astype(np.float32))
        self.baked = False

    @property
    def defines(self) -> list[str]:
        """The preprocessor definitions of the lit programs."""
        return [f"N_SUNS {len(self.lighting.suns)}", f"N_LAMPS {len(self.lamps)}",
                f"N_TILES {len(self.tiles)}", f"PCF {self.lighting.pcf}",
                *(["LIGHT_MAP"] if self.baked else [])]

    def bake(self, ctx: moderngl.Context, stack: np.ndarray) -> list[np.ndarray] | None:
        """The textures with the light baked in, every mipmap level (see the module), or None
        where the world does not allow it: an untextured triangle, UVs outside [0, 1], or two
        triangles on one texel (the views then shade every fragment with the shadow maps).

        Args:
            ctx: the context (current).
            stack: the renderer's textures (L, H, W) uint8, row 0 at v = 0.

        Returns:
            Per mipmap level n (of GL's chain, level 0 first) a (2 L, H_n, W_n) uint8 stack:
            layer 2 k the texture k's level n times E on the side a view sees where
            gl_FrontFacing, 2 k + 1 on the other; uncovered texels copy the nearest covered one.
        """
        import moderngl

        v = self.vertices
        if not np.all(v["layer"] >= 0) or not np.all(np.abs(v["uv"] - 0.5) <= 0.5 + 1e-6):
            return None
        layers, h, w = stack.shape
        prog = ctx.program(vertex_shader=BAKE_VERTEX_SHADER,
                           fragment_shader=self.head + BAKE_FRAGMENT_SHADER)
        self.configure(prog)
        _set(prog, "tex", 0)
        vbo = ctx.buffer(v.tobytes())
        vao = ctx.vertex_array(prog, [(vbo, "3f 2f 1i 4x 3f", "in_pos", "in_uv", "in_layer",
                                       "in_normal")], skip_errors=True)
        tex = ctx.texture_array((w, h, layers), 1, np.ascontiguousarray(stack).tobytes(),
                                alignment=1)
        tex.build_mipmaps()  # the chain a view samples: each level is baked from its own
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        out: list[np.ndarray] = []
        for level in range(int(np.log2(max(w, h))) + 1):
            size = (max(1, w >> level), max(1, h >> level))
            baked = self._bake_level(ctx, prog, vao, tex, layers, level, size,
                                     out[-1] if out else None)
            if baked is None:
                break
            out.append(baked)
        ctx.disable(moderngl.BLEND)
        for obj in (tex, vao, vbo, prog):
            obj.release()
        self.baked = baked is not None
        return out if self.baked else None

    def _bake_level(self, ctx: moderngl.Context, prog: moderngl.Program,
                    vao: moderngl.VertexArray, tex: moderngl.TextureArray, layers: int,
                    level: int, size: tuple[int, int], finer: np.ndarray | None
                    ) -> np.ndarray | None:
        """One mipmap level (2 L, H_n, W_n) of :meth:`bake`, or None (level 0 only) where two
        triangles cover one texel; a layer no triangle covers at this level (a chart smaller
        than a texel) is the finer level averaged 2 x 2."""
        w, h = size
        target = ctx.texture((w, h), 4)
        fbo = ctx.framebuffer(color_attachments=[target])
        tex.use(0)
        self.use()
        fbo.use()
        _set(prog, "level", level)
        out = np.empty((2 * layers, h, w), np.uint8)
        try:
            for k in range(layers):
                fbo.clear(0.0, 0.0, 0.0, 0.0)
                _set(prog, "layer", k)
                vao.render()
                texels = np.frombuffer(fbo.read(components=4, alignment=1), np.uint8)
                texels = texels.reshape(h, w, 4)
                if level == 0 and int(texels[..., 2].max()) > 1:  # two triangles on a texel
                    return None
                covered = texels[..., 2] >= 1
                for side in range(2):
                    if covered.any() or finer is None:
                        out[2 * k + side] = _fill_uncovered(texels[..., side], covered)
                    else:
                        out[2 * k + side] = _halve(finer[2 * k + side], (h, w))
        finally:
            fbo.release()
            target.release()
        return out

    @property
    def head(self) -> str:
        """The ``#version`` line and :attr:`defines` that a lit fragment shader follows."""
        return "#version 330\n" + "".join(f"#define {d}\n" for d in self.defines)

    def _draw_maps(self, ctx: moderngl.Context, points: np.ndarray) -> moderngl.Texture:
        """Pack the tiles into one atlas and draw every shadow map into it."""
        import moderngl

        x = y = row = width = 0
        for t in sorted(self.tiles, key=lambda t: -t.size):
            if x + t.size > ATLAS_WIDTH:
                x, y, row = 0, y + row, 0
            t.x, t.y = x, y
            x += t.size
            row = max(row, t.size)
            width = max(width, x)
        height = y + row
        atlas = ctx.texture((width, height), 1, dtype="f4")
        atlas.filter = (moderngl.NEAREST, moderngl.NEAREST)
        fbo = ctx.framebuffer(color_attachments=[atlas],
                              depth_attachment=ctx.depth_renderbuffer((width, height)))
        openings = self.lighting.openings
        head = f"#define N_OPEN {len(openings)}\n"
        frag = SHADOW_FRAGMENT_SHADER.replace("#version 330\n", "#version 330\n" + head, 1)
        prog = ctx.program(vertex_shader=SHADOW_VERTEX_SHADER, fragment_shader=frag)
        for i, o in enumerate(openings):
            for name, value in (("open_o", o.origin), ("open_u", o.edge_u),
                                ("open_v", o.edge_v)):
                _set(prog, f"{name}[{i}]", value)
            _set(prog, f"open_t[{i}]", o.thickness_m)
        vbo = ctx.buffer(np.ascontiguousarray(points, dtype=np.float32).tobytes())
        vao = ctx.vertex_array(prog, [(vbo, "3f", "in_pos")])
        fbo.use()
        fbo.clear(_FAR, _FAR, _FAR, _FAR, depth=1.0)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        for t in self.tiles:
            fbo.viewport = (t.x, t.y, t.size, t.size)
            _set(prog, "mvp", tuple(np.asarray(t.mvp, np.float32).T.reshape(-1).tolist()))
            _set(prog, "light", t.light)
            _set(prog, "is_sun", int(t.is_sun))
            vao.render()
        ctx.finish()
        vao.release()
        vbo.release()
        prog.release()
        fbo.release()
        return atlas

    def configure(self, prog: moderngl.Program) -> None:
        """Set a lit program's uniforms (texture unit 1: the shadow atlas)."""
        lt = self.lighting
        _set(prog, "ambient", lt.ambient)
        if self.tiles:
            _set(prog, "shadow_atlas", 1)
        for i, s in enumerate(lt.suns):
            _set(prog, f"sun_dir[{i}]", s.direction)
            _set(prog, f"sun_e[{i}]", s.irradiance)
            _set(prog, f"sun_tile[{i}]", self.sun_tile[i])
        for i, p in enumerate(self.lamps):
            _set(prog, f"lamp_pos[{i}]", p.position)
            _set(prog, f"lamp_i[{i}]", p.intensity)
            _set(prog, f"lamp_axis[{i}]", p.axis if p.axis is not None else (0.0, 0.0, 0.0))
            _set(prog, f"lamp_tile[{i}]", self.lamp_tile[i])
        for k, t in enumerate(self.tiles):
            _set(prog, f"tile_mvp[{k}]", tuple(np.asarray(t.mvp, np.float32).T.reshape(-1)
                                               .tolist()))
            _set(prog, f"tile_rect[{k}]", (t.x, t.y, t.size))
            _set(prog, f"tile_texel[{k}]", t.texel)

    def use(self) -> None:
        """Bind the shadow atlas to texture unit 1."""
        if self.atlas is not None:
            self.atlas.use(1)

    def release(self) -> None:
        """Free the atlas."""
        if self.atlas is not None:
            self.atlas.release()
            self.atlas = None


def _fill_uncovered(values: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """``values`` (H, W) with every texel that no triangle covers set to its nearest covered
    texel's (so that filtering at a chart's border never mixes in an empty texel)."""
    if covered.all() or not covered.any():
        return values
    from scipy import ndimage

    idx = ndimage.distance_transform_edt(~covered, return_distances=False, return_indices=True)
    return values[idx[0], idx[1]]


def _halve(finer: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``finer`` (H, W) uint8 averaged over 2 x 2 blocks to ``shape`` (a mipmap level down)."""
    h, w = shape
    f = finer.astype(np.float64)
    if f.shape[0] > h:
        f = 0.5 * (f[0:2 * h:2] + f[1:2 * h:2])
    if f.shape[1] > w:
        f = 0.5 * (f[:, 0:2 * w:2] + f[:, 1:2 * w:2])
    return np.round(f).astype(np.uint8)


def _set(prog: moderngl.Program, name: str, value: object) -> None:
    """Set uniform ``name`` (an element of an array by ``name[i]``) where the program uses it."""
    import moderngl

    base, _, rest = name.partition("[")
    try:
        member = prog[base]
    except KeyError:
        return  # optimised away (e.g. a light the compiler proved unused)
    if not isinstance(member, moderngl.Uniform):
        raise TypeError(f"program member {base!r} is not a uniform")
    if not rest:
        member.value = value
        return
    index = int(rest.rstrip("]"))
    size = member.array_length
    if index >= size:
        return
    values = list(member.value) if size > 1 else [member.value]
    values[index] = value
    member.value = values if size > 1 else values[0]
