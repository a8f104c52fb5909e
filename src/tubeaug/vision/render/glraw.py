"""The few raw OpenGL calls moderngl does not wrap: a layered framebuffer with a depth array.

moderngl has no depth texture arrays, and a layered framebuffer needs every attachment layered;
so the depth array and the framebuffer object are made here through ``eglGetProcAddress`` (the
context is current on this thread, as moderngl leaves it) and handed back to moderngl with
``Context.detect_framebuffer``. Works the same on Mesa and on NVIDIA's EGL.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

if TYPE_CHECKING:
    import moderngl

    #: A ctypes type as ``CFUNCTYPE`` takes it for a result or an argument.
    _CType: TypeAlias = type[ctypes._SimpleCData[Any]] | type[ctypes._Pointer[Any]]

GL_TEXTURE_2D_ARRAY = 0x8C1A
GL_DEPTH_COMPONENT24 = 0x81A6
GL_DEPTH_COMPONENT = 0x1902
GL_UNSIGNED_INT = 0x1405
GL_TEXTURE_MIN_FILTER = 0x2801
GL_TEXTURE_MAG_FILTER = 0x2800
GL_NEAREST = 0x2600
GL_FRAMEBUFFER = 0x8D40
GL_COLOR_ATTACHMENT0 = 0x8CE0
GL_DEPTH_ATTACHMENT = 0x8D00
GL_FRAMEBUFFER_COMPLETE = 0x8CD5

_U = ctypes.c_uint
_I = ctypes.c_int


@functools.lru_cache(maxsize=1)
def _egl() -> ctypes.CDLL:
    name = ctypes.util.find_library("EGL") or "libEGL.so.1"
    lib = ctypes.CDLL(name)
    lib.eglGetProcAddress.restype = ctypes.c_void_p
    lib.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    return lib


@functools.cache
def _fn(name: str, restype: _CType | None, *argtypes: _CType) -> Callable[..., Any]:
    """The GL function ``name`` with result type ``restype`` (None: void) and ``argtypes``.

    A ctypes foreign function takes and returns untyped values, hence ``Callable[..., Any]``.
    """
    address = _egl().eglGetProcAddress(name.encode())
    if not address:
        raise RuntimeError(f"OpenGL function {name} is unavailable")
    return ctypes.CFUNCTYPE(restype, *argtypes)(address)


@dataclass
class LayeredTarget:
    """A framebuffer whose colour (R8) and depth attachments are arrays of ``layers`` images.

    Attributes:
        fbo: the moderngl wrapper of the framebuffer (use, clear, viewport).
        color: the moderngl TextureArray (width, height, layers) the views are drawn into.
        layers: number of layers.
    """

    fbo: moderngl.Framebuffer
    color: moderngl.TextureArray
    layers: int


def layered_target(ctx: moderngl.Context, width: int, height: int, layers: int) -> LayeredTarget:
    """Create a layered framebuffer of ``layers`` (width x height) R8 images with depth.

    The texture binding of the active unit is changed: rebind textures afterwards.
    """
    color = ctx.texture_array((width, height, layers), 1)
    depth = _U()
    _fn("glGenTextures", None, _I, ctypes.POINTER(_U))(1, ctypes.byref(depth))
    _fn("glBindTexture", None, _U, _U)(GL_TEXTURE_2D_ARRAY, depth.value)
    _fn("glTexImage3D", None, _U, _I, _I, _I, _I, _I, _I, _U, _U, ctypes.c_void_p)(
        GL_TEXTURE_2D_ARRAY, 0, GL_DEPTH_COMPONENT24, width, height, layers, 0,
        GL_DEPTH_COMPONENT, GL_UNSIGNED_INT, None)
    tex_parameter = _fn("glTexParameteri", None, _U, _U, _I)
    tex_parameter(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MIN_FILTER, GL_NEAREST)
    tex_parameter(GL_TEXTURE_2D_ARRAY, GL_TEXTURE_MAG_FILTER, GL_NEAREST)
    fbo = _U()
    _fn("glGenFramebuffers", None, _I, ctypes.POINTER(_U))(1, ctypes.byref(fbo))
    _fn("glBindFramebuffer", None, _U, _U)(GL_FRAMEBUFFER, fbo.value)
    attach = _fn("glFramebufferTexture", None, _U, _U, _U, _I)
    attach(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, color.glo, 0)
    attach(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, depth.value, 0)
    status = _fn("glCheckFramebufferStatus", _U, _U)(GL_FRAMEBUFFER)
    if status != GL_FRAMEBUFFER_COMPLETE:
        raise RuntimeError(f"layered framebuffer incomplete (status 0x{status:x})")
    return LayeredTarget(ctx.detect_framebuffer(fbo.value), color, layers)


GL_UNPACK_ALIGNMENT = 0x0CF5
GL_RED = 0x1903
GL_UNSIGNED_BYTE = 0x1401


def write_array_level(texture: moderngl.TextureArray, level: int, data: bytes) -> None:
    """Overwrite mipmap ``level`` of an R8 texture array (already mipmapped, so that the level
    exists) with ``data`` (layers x height x width bytes, row 0 first; moderngl writes level 0
    only). The texture binding of the active unit is changed."""
    width, height, layers = texture.size
    w, h = max(1, width >> level), max(1, height >> level)
    if len(data) != w * h * layers:
        raise ValueError(f"level {level} needs {w * h * layers} bytes, got {len(data)}")
    _fn("glBindTexture", None, _U, _U)(GL_TEXTURE_2D_ARRAY, texture.glo)
    _fn("glPixelStorei", None, _U, _I)(GL_UNPACK_ALIGNMENT, 1)
    _fn("glTexSubImage3D", None, _U, _I, _I, _I, _I, _I, _I, _I, _U, _U, ctypes.c_char_p)(
        GL_TEXTURE_2D_ARRAY, level, 0, 0, 0, w, h, layers, GL_RED, GL_UNSIGNED_BYTE, data)
