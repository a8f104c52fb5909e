"""Headless batched grayscale renderer: moderngl on an EGL context (Mesa llvmpipe or a GPU).

Design. The world is uploaded once: one vertex buffer (position, uv, texture layer, luminance),
one index buffer and one mipmapped single-channel texture array (all textures resized to one
common size; UVs are normalised, so that changes nothing). The fragment shader writes luminance
into a single-channel (R8) target, so one byte per pixel crosses back. The clear colour is white:
where the world has no surface the image is white (255). A batch of B poses is drawn in one of
two layouts, then read back with one call:

* ``"layers"`` (default where ``GL_ARB_shader_viewport_layer_array`` exists, as on Mesa and
  NVIDIA): a layered framebuffer of B images; one instanced draw call, each instance with its
  own clip matrix (P_cv T_CI, see :mod:`tubeaug.vision.camera.pinhole`) writing ``gl_Layer``.
  Every view is rasterised at the same window position, so the bytes of a view do not depend on
  the batch it was drawn in (bit-identical across batch sizes).
* ``"tiles"``: one large framebuffer cut into a grid of W x H tiles; per view the viewport moves
  to the view's tile and the world is drawn. The window offset changes floating-point rounding,
  so a view may differ by a grey level (and, at a few pixels on the edge between two surfaces, by
  more) between batch sizes. The two layouts' speeds are measured in ``docs/vision.md``.

On Mesa llvmpipe the rasteriser runs on worker threads while vertex processing and the driver's
set-up run on the calling thread, so several processes
(:class:`tubeaug.vision.render.pool.RendererPool`) scale better than one; on a GPU (NVIDIA EGL) the
same code runs unchanged (``device_index``).

Light: a World whose ``lighting`` is None (the default) is drawn unlit, exactly as above; a lit
World gets its own vertex buffer (one vertex per triangle corner, with the triangle's normal),
shadow maps drawn once and Lambertian shaders (:mod:`tubeaug.vision.render.shading`).

Large meshes: above ``cull_min_triangles`` triangles, faces are sorted into cubic cells and each
view draws only the cells whose bounding boxes meet its view frustum
(:mod:`tubeaug.vision.render.culling`); a downward camera sees a few square metres of a room.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.vision.camera.pinhole import CameraConfig, clip_from_world
from tubeaug.vision.render.base import StateRendering, check_poses
from tubeaug.vision.render.culling import Cells
from tubeaug.vision.render.glraw import layered_target, write_array_level
from tubeaug.vision.render.shading import (
    LIT_FRAGMENT_SHADER,
    LIT_VERTEX_SHADER,
    Shading,
    vertex_shader,
)
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import World, WorldConfig

if TYPE_CHECKING:
    import moderngl
    from moderngl import VertexArray

    from tubeaug.vision.render.glraw import LayeredTarget

DEBIAN_PACKAGES = ("libegl1", "libegl-mesa0", "libgl1-mesa-dri")
#: Most pixels of one pass (2048 x 2048): larger batches are drawn in several passes.
MAX_PASS_PIXELS = 2048 * 2048
LAYOUTS = ("auto", "layers", "tiles")
_LAYER_EXTENSION = "GL_ARB_shader_viewport_layer_array"

_VERTEX_SHADER = vertex_shader(lit=False)

_FRAGMENT_SHADER = """
#version 330
uniform sampler2DArray tex;
in vec2 v_uv;
flat in int v_layer;
in float v_shade;
out float f_lum;
void main() {
    // Sampled outside the branch so that the mipmap level's derivatives are defined.
    float t = texture(tex, vec3(v_uv, float(max(v_layer, 0)))).r;
    f_lum = (v_layer < 0 ? 1.0 : t) * v_shade;
}
"""


class EGLUnavailableError(ConfigError):
    """No headless EGL device could be opened (a missing system library or driver)."""


def create_egl_context(device_index: int = 0) -> moderngl.Context:
    """A standalone moderngl context (GL >= 3.3) on EGL device ``device_index``.

    Raises:
        EGLUnavailableError: naming the Debian packages that provide EGL and Mesa's drivers.
    """
    import moderngl

    try:
        # moderngl's stub types every backend setting as a dict (``**settings: Dict[str, Any]``);
        # glcontext takes ``backend`` as a str and ``device_index`` as an int.
        ctx = moderngl.create_standalone_context(
            require=330, backend="egl", device_index=device_index)  # type: ignore[arg-type]
    except Exception as e:  # glcontext raises plain Exceptions / OSErrors
        if "requested device index" in str(e):
            raise EGLUnavailableError("renderer.device_index",
                                      f"EGL device {device_index} does not exist ({e})") from None
        raise EGLUnavailableError(
            "renderer.egl",
            f"no EGL device {device_index} could be opened for headless rendering ({e}); "
            f"install the Debian packages {' '.join(DEBIAN_PACKAGES)} "
            f"(sudo apt-get install {' '.join(DEBIAN_PACKAGES)}), or the NVIDIA driver's EGL "
            "library on a GPU machine",
        ) from None
    return ctx


def _texture_stack(world: World, max_side: int) -> np.ndarray:
    """All textures resized to one common (H, W), flipped for GL: (L, H, W) uint8."""
    from PIL import Image

    if not world.textures:
        return np.full((1, 1, 1), 255, np.uint8)
    h = min(max(t.shape[0] for t in world.textures), max_side)
    w = min(max(t.shape[1] for t in world.textures), max_side)
    layers = []
    for t in world.textures:
        if t.shape != (h, w):
            t = np.asarray(Image.fromarray(t).resize((w, h), Image.Resampling.LANCZOS))
        layers.append(np.flipud(t))  # GL texture row 0 is the first row uploaded: v = 0
    return np.ascontiguousarray(np.stack(layers))


#: light maps baked in this process, by what they depend on (the world's lit vertices, its
#: textures, its lighting): a job makes several renderers of one lit world (the demonstration's
#: film, the flights, the video), and each bake costs seconds; at most a few worlds are kept
_BAKED: OrderedDict[str, list[np.ndarray] | None] = OrderedDict()
_BAKED_KEEP = 4


def _baked(shading: Shading, ctx: moderngl.Context, stack: np.ndarray, world: World
           ) -> list[np.ndarray] | None:
    """``shading.bake(ctx, stack)``, computed once per process for the same inputs (the bake
    is deterministic: the cached arrays are the bytes a new bake gives)."""
    key = hashlib.sha256(b"".join([shading.vertices.tobytes(), np.ascontiguousarray(stack)
                                   .tobytes(), repr(world.lighting).encode()])).hexdigest()
    if key not in _BAKED:
        _BAKED[key] = shading.bake(ctx, stack)
        while len(_BAKED) > _BAKED_KEEP:
            _BAKED.popitem(last=False)
    _BAKED.move_to_end(key)
    shading.baked = _BAKED[key] is not None  # as the bake itself sets it
    return _BAKED[key]


class RendererOptions(TypedDict, total=False):
    """The keyword options of :class:`Renderer` besides ``max_batch`` (as a pool passes them on).

    Attributes:
        device_index: EGL device to open.
        layout: ``"layers"``, ``"tiles"`` or ``"auto"``.
        anisotropy: anisotropic texture filtering level (1 = off).
        cull_cell_m: cell size of the frustum culling of large meshes [m]; 0 disables it.
        cull_min_triangles: worlds with more triangles than this are culled.
        light_map: whether a lit world's irradiance is baked into a light map.
    """

    device_index: int
    layout: str
    anisotropy: float
    cull_cell_m: float
    cull_min_triangles: int
    light_map: bool


class Renderer(StateRendering):
    """Renders grayscale views of a World through a pinhole camera, many per call.

    Args:
        world: a World, or a WorldConfig to build one (default: the procedural room).
        camera: intrinsics, resolution and mounting.
        max_batch: most views drawn per pass (also capped at ``MAX_PASS_PIXELS`` pixels).
        device_index: EGL device to open (0: the first; llvmpipe on a CPU-only machine).
        layout: ``"layers"``, ``"tiles"`` or ``"auto"`` (layers where supported).
        anisotropy: anisotropic texture filtering level (1 = off; its cost: docs/vision.md).
        cull_cell_m: cell size of the CPU frustum culling of large meshes [m]; 0 disables it.
        cull_min_triangles: worlds with more triangles than this are culled.
        light_map: a lit world's textured surfaces read their irradiance from a light map baked
            once (where the world's UVs allow it; :mod:`~tubeaug.vision.render.shading`); False
            shades every fragment with the shadow maps (the reference the light map matches).

    Raises:
        EGLUnavailableError: when no EGL device can be opened.
        ConfigError: bad arguments.
    """

    def __init__(self, world: World | WorldConfig | None = None,
                 camera: CameraConfig | None = None, *, max_batch: int = 1024,
                 device_index: int = 0, layout: str = "auto", anisotropy: float = 1.0,
                 cull_cell_m: float = 1.0, cull_min_triangles: int = 5000,
                 light_map: bool = True) -> None:
        import moderngl

        require(max_batch > 0, "renderer.max_batch", f"must be positive, got {max_batch}")
        require(layout in LAYOUTS, "renderer.layout", f"must be one of {LAYOUTS}, got {layout!r}")
        require(anisotropy >= 1.0, "renderer.anisotropy", "must be >= 1 (1 disables it)")
        require(cull_cell_m >= 0, "renderer.cull_cell_m", "must be >= 0 (0 disables culling)")
        self.world = world if isinstance(world, World) else build_world(world or WorldConfig())
        self.camera = camera if camera is not None else CameraConfig()
        w, h = self.camera.width, self.camera.height
        self.max_batch = int(max(1, min(max_batch, MAX_PASS_PIXELS // (w * h))))
        ctx = create_egl_context(device_index)
        self.ctx: moderngl.Context | None = ctx
        self.gl_renderer = str(ctx.info.get("GL_RENDERER", "unknown"))
        has_layers = _LAYER_EXTENSION in ctx.extensions
        if layout == "layers" and not has_layers:
            self.close()
            raise ConfigError("renderer.layout", f"'layers' needs {_LAYER_EXTENSION}, which "
                                                 f"{self.gl_renderer} lacks; use 'tiles'")
        self.layout = "layers" if layout == "auto" and has_layers else layout
        self.layout = "tiles" if self.layout == "auto" else self.layout
        if self.layout == "layers":
            layers = int(ctx.info.get("GL_MAX_ARRAY_TEXTURE_LAYERS", 256))
            self.max_batch = min(self.max_batch, layers)
        wd = self.world
        self._cells = Cells(wd, cull_cell_m) if (wd.n_triangles > cull_min_triangles
                                                 and cull_cell_m > 0) else None
        faces = wd.faces if self._cells is None else wd.faces[self._cells.order]
        # A lit world (lighting not None) has its own vertices (one per triangle corner, with
        # the triangle's normal) and programs; an unlit world is drawn exactly as before.
        self._shading = Shading(ctx, wd, faces) if wd.lighting is not None else None
        stack = _texture_stack(wd, int(ctx.info["GL_MAX_TEXTURE_SIZE"]))
        baked = _baked(self._shading, ctx, stack, wd) if self._shading is not None and light_map \
            else None
        if self._shading is None:
            vdata = np.zeros(len(wd.vertices), dtype=[("p", "f4", 3), ("uv", "f4", 2),
                                                       ("layer", "i4"), ("shade", "f4")])
            vdata["p"], vdata["uv"], vdata["layer"], vdata["shade"] = (
                wd.vertices, wd.uv, wd.layer, wd.shade)
            vbo = ctx.buffer(vdata.tobytes())
            ibo = ctx.buffer(np.ascontiguousarray(faces, dtype=np.int32).tobytes())
            attrs: tuple = (vbo, "3f 2f 1i 1f", "in_pos", "in_uv", "in_layer", "in_shade")
        else:
            vbo = ctx.buffer(self._shading.vertices.tobytes())
            ibo = ctx.buffer(np.arange(3 * len(faces), dtype=np.int32).tobytes())
            attrs = (vbo, "3f 2f 1i 1f 3f", "in_pos", "in_uv", "in_layer", "in_shade",
                     "in_normal")
        lit = self._shading is not None  # (an ambient-only program drops the normals)
        # Plain program (uniform clip matrix): tiles, and single views in either layout.
        self._prog = self._program([])
        self._vao = ctx.vertex_array(self._prog, [attrs], ibo, index_element_size=4,
                                     skip_errors=lit)
        if self.layout == "layers" and self._cells is not None:  # one draw per view and cell
            self._prog_layer = self._program(["LAYERED"])
            self._vao_layer = ctx.vertex_array(self._prog_layer, [attrs], ibo,
                                               index_element_size=4, skip_errors=lit)
        elif self.layout == "layers":  # one instanced draw per pass
            self._inst = ctx.buffer(reserve=self.max_batch * 64)
            self._prog_inst = self._program(["LAYERED", "INSTANCED"])
            self._vao_inst = ctx.vertex_array(self._prog_inst,
                                              [attrs, (self._inst, "16f/i", "in_mvp")], ibo,
                                              index_element_size=4, skip_errors=lit)
        levels = [stack] if baked is None else baked
        self._tex = ctx.texture_array((levels[0].shape[2], levels[0].shape[1],
                                       levels[0].shape[0]), 1, levels[0].tobytes(), alignment=1)
        self._tex.build_mipmaps()
        for n, level in enumerate(levels[1:], 1):  # a light map's own levels (shading.py)
            write_array_level(self._tex, n, level.tobytes())
        self._tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        self._tex.anisotropy = anisotropy
        self._targets: dict[int, LayeredTarget] = {}
        # One view per call (a closed loop) is fastest in a plain framebuffer of its own size;
        # rasterised at the same window position, its bytes equal those of a layer.
        self._fbo_one = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h), 1)],
                                        depth_attachment=ctx.depth_renderbuffer((w, h)))
        if self.layout == "tiles":
            self._gx = max(1, min(self.max_batch, 2048 // w))
            gy = -(-self.max_batch // self._gx)
            size = (self._gx * w, gy * h)
            self._fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, 1)],
                                        depth_attachment=ctx.depth_renderbuffer(size))
            self._readback = bytearray(size[0] * size[1])
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)

    def _program(self, defines: list[str]) -> moderngl.Program:
        head = "#version 330\n"
        if "LAYERED" in defines:
            head += f"#extension {_LAYER_EXTENSION} : require\n"
        head += "".join(f"#define {d}\n" for d in defines)
        if self._shading is None:
            prog = self._context().program(vertex_shader=head + _VERTEX_SHADER,
                                           fragment_shader=_FRAGMENT_SHADER)
        else:
            prog = self._context().program(vertex_shader=head + LIT_VERTEX_SHADER,
                                           fragment_shader=self._shading.head
                                           + LIT_FRAGMENT_SHADER)
            self._shading.configure(prog)
        _uniform(prog, "tex").value = 0
        return prog

    @property
    def lit(self) -> bool:
        """Whether the world is shaded by a Lighting (False: the unlit renderer)."""
        return self._shading is not None

    def _context(self) -> moderngl.Context:
        """The GL context, or a ConfigError once the renderer is closed."""
        if self.ctx is None:
            raise ConfigError("renderer", "is closed")
        return self.ctx

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the GL context and its objects."""
        ctx = getattr(self, "ctx", None)
        shading = getattr(self, "_shading", None)
        if shading is not None and ctx is not None:
            shading.release()
        if ctx is not None:
            ctx.release()
            self.ctx = None

    def render(self, poses: np.ndarray) -> np.ndarray:
        """Images (B, H, W) uint8 of camera poses T_IC (B, 4, 4), row 0 at the top; 255 = empty."""
        poses = check_poses(poses)
        ctx = self._context()
        cam = self.camera
        out = np.empty((len(poses), cam.height, cam.width), np.uint8)
        mvp = clip_from_world(poses, cam)
        draw = self._draw_layers if self.layout == "layers" else self._draw_tiles
        if len(poses) == 1:
            draw = self._draw_tiles
        with ctx:  # make this renderer's context current (several may share a thread)
            if self._shading is not None:
                self._shading.use()
            self._tex.use(0)
            for s in range(0, len(poses), self.max_batch):
                draw(mvp[s:s + self.max_batch], out[s:s + self.max_batch])
        return out

    def _draw_cells(self, vao: VertexArray, mvp: np.ndarray) -> None:
        """Draw with ``vao`` only the cells a view (clip matrix (4, 4)) can see."""
        assert self._cells is not None  # called only for culled worlds
        for first, count in self._cells.visible_ranges(mvp):
            vao.render(first=3 * first, vertices=3 * count)

    def _target(self, n: int) -> LayeredTarget:
        """The layered target for a pass of n views: capacity the next power of two."""
        cap = min(self.max_batch, 1 << max(0, n - 1).bit_length())
        if cap not in self._targets:
            self._targets[cap] = layered_target(self._context(), self.camera.width,
                                                self.camera.height, cap)
            if self._shading is not None:
                self._shading.use()
            self._tex.use(0)  # creating the depth array changed the active unit's binding
        return self._targets[cap]

    def _draw_layers(self, mvp: np.ndarray, out: np.ndarray) -> None:
        """Draw len(mvp) <= max_batch views into the layers of one target, read them back."""
        w, h = self.camera.width, self.camera.height
        n = len(mvp)
        target = self._target(n)
        target.fbo.use()
        target.fbo.viewport = (0, 0, w, h)
        target.fbo.clear(1.0, 1.0, 1.0, 1.0, depth=1.0)
        mats = np.ascontiguousarray(mvp.transpose(0, 2, 1), dtype=np.float32)
        if self._cells is None:
            self._inst.write(mats.tobytes())
            self._vao_inst.render(instances=n)
        else:
            uniform = _uniform(self._prog_layer, "mvp")
            layer = _uniform(self._prog_layer, "layer")
            for i in range(n):
                uniform.write(mats[i].tobytes())
                layer.value = i
                self._draw_cells(self._vao_layer, mvp[i])
        images = np.empty((target.layers, h, w), np.uint8)
        target.color.read_into(images, alignment=1)
        out[:] = images[:n]

    def _draw_tiles(self, mvp: np.ndarray, out: np.ndarray) -> None:
        """Draw len(mvp) <= max_batch views into their tiles and read them back into ``out``."""
        w, h = self.camera.width, self.camera.height
        n = len(mvp)
        gx = self._gx if n > 1 else 1
        rows = -(-n // gx)
        cols = gx if rows > 1 else n
        region = (0, 0, cols * w, rows * h)
        fbo = self._fbo if n > 1 else self._fbo_one
        fbo.use()
        fbo.viewport = region
        fbo.clear(1.0, 1.0, 1.0, 1.0, depth=1.0, viewport=region)
        mats = np.ascontiguousarray(mvp.transpose(0, 2, 1), dtype=np.float32)
        uniform = _uniform(self._prog, "mvp")
        for i in range(n):
            # Clipping to the clip volume keeps every fragment inside the viewport (GL spec), so
            # no scissor is needed (its cost: docs/vision.md); tests check tiles never bleed.
            fbo.viewport = ((i % gx) * w, (i // gx) * h, w, h)
            uniform.write(mats[i].tobytes())
            if self._cells is None:
                self._vao.render()
            else:
                self._draw_cells(self._vao, mvp[i])
        if n == 1:
            fbo.read_into(out, viewport=region, components=1, alignment=1)
            return
        size = region[2] * region[3]
        fbo.read_into(self._readback, viewport=region, components=1, alignment=1)
        grid = np.frombuffer(self._readback, np.uint8, count=size).reshape(rows, h, cols, w)
        out[:] = grid.transpose(0, 2, 1, 3).reshape(rows * cols, h, w)[:n]


def _uniform(prog: moderngl.Program, name: str) -> moderngl.Uniform:
    """The uniform ``name`` of ``prog`` (a program's members also hold blocks and attributes)."""
    import moderngl

    member = prog[name]
    if not isinstance(member, moderngl.Uniform):
        raise TypeError(f"program member {name!r} is a {type(member).__name__}, not a uniform")
    return member
