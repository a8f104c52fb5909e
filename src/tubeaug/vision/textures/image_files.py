"""Texture images as the camera's luminance: 8-bit and 16-bit PNG, JPEG, TIFF, ... and OpenEXR.

Luminance is Rec. 601 luma of the display (sRGB-encoded) values, Y = 0.299 R + 0.587 G + 0.114 B,
as Pillow's ``convert("L")`` computes it (the camera is grayscale; renders compare grey levels).

* 8-bit images are display values and are used as they are.
* 16-bit images (Pillow's ``I;16`` modes) are display values too, scaled by 255/65535 (Pillow's
  own ``convert("L")`` would clip them to white).
* OpenEXR holds linear, scene-referred floats (the convention of the format and of Meshroom's
  EXR textures). They are clipped to [0, 1] (NaN -> 0) and encoded with the sRGB transfer
  function (IEC 61966-2-1: 12.92 x below 0.0031308, 1.055 x^(1/2.4) - 0.055 above) to 8-bit
  display values, then converted to luminance like an 8-bit image. An EXR texture thus renders
  with the grey levels of the sRGB PNG a tool would have written instead; values above 1 (HDR)
  saturate to white. Channels: ``RGB``/``RGBA`` (or separate ``R``, ``G``, ``B``), or ``Y``.
  Read with the OpenEXR project's Python bindings (package ``openexr``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_REC601 = np.array([0.299, 0.587, 0.114], dtype=np.float32)


class TextureReadError(ValueError):
    """A texture image that cannot be read (the message says why)."""


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (linear in [0, 1] -> encoded in [0, 1]); clips first."""
    x = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def srgb_to_linear(v: np.ndarray) -> np.ndarray:
    """The inverse transfer function (encoded in [0, 1] -> linear in [0, 1])."""
    v = np.clip(np.asarray(v, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, np.power((v + 0.055) / 1.055, 2.4))


def luminance_rgb(rgb: np.ndarray) -> np.ndarray:
    """Rec. 601 luminance in [0, 1] of uint8 display colours (..., >= 3)."""
    rgb = np.asarray(rgb, dtype=np.float32)[..., :3] / 255.0
    return rgb @ _REC601


def _l_of_rgb8(rgb8: np.ndarray) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.fromarray(np.ascontiguousarray(rgb8), "RGB").convert("L"),
                      dtype=np.uint8).copy()


def luminance_image(image: object) -> np.ndarray:
    """A PIL image (or array) as a (H, W) uint8 luminance array, row 0 at the top."""
    from PIL import Image

    if not isinstance(image, Image.Image):
        image = Image.fromarray(np.asarray(image))
    if image.mode.startswith("I;16") or image.mode == "I":
        a = np.asarray(image, dtype=np.float64)
        if image.mode == "I" and a.max() <= 255:  # 8-bit values in a 32-bit container
            return np.clip(np.rint(a), 0, 255).astype(np.uint8)
        return np.clip(np.rint(a * (255.0 / 65535.0)), 0, 255).astype(np.uint8)
    if image.mode == "F":  # float TIFF: display values in [0, 1]
        return np.rint(np.clip(np.nan_to_num(np.asarray(image)), 0, 1) * 255).astype(np.uint8)
    if image.mode in ("RGBA", "LA", "P", "PA", "CMYK", "YCbCr", "LAB", "HSV", "1"):
        image = image.convert("RGB")
    return np.asarray(image.convert("L"), dtype=np.uint8).copy()


def read_exr_linear(path: Path) -> np.ndarray:
    """The linear colour (H, W, 3) or luminance (H, W) of an OpenEXR file's first part, in the
    file's pixel type (float16 or float32)."""
    try:
        import OpenEXR
    except ImportError:  # pragma: no cover - a declared dependency
        raise TextureReadError("reading OpenEXR needs the 'openexr' package "
                               "(pip install openexr)") from None
    try:
        with OpenEXR.File(str(path)) as f:
            channels = {name: np.asarray(ch.pixels) for name, ch in f.channels().items()}
    except Exception as e:  # the bindings raise RuntimeError/OSError variants
        raise TextureReadError(f"is not a readable OpenEXR file ({e})") from None
    for key in ("RGBA", "RGB"):
        if key in channels:
            return channels[key][..., :3]
    if all(c in channels for c in "RGB"):
        return np.stack([channels[c] for c in "RGB"], -1)
    if "Y" in channels:
        return channels["Y"]
    raise TextureReadError(f"has no RGB or Y channels (channels: {', '.join(sorted(channels))})")


def exr_luminance(linear: np.ndarray, rows: int = 256) -> np.ndarray:
    """8-bit luminance (H, W) of linear EXR values: sRGB-encode to 8 bits, then Rec. 601.

    Converted ``rows`` image rows at a time, so an 8k texture needs no float64 copy of itself.
    """
    out = np.empty(linear.shape[:2], np.uint8)
    for r in range(0, len(linear), rows):
        encoded = np.rint(linear_to_srgb(linear[r:r + rows]) * 255.0).astype(np.uint8)
        out[r:r + rows] = encoded if encoded.ndim == 2 else _l_of_rgb8(encoded)
    return out


def read_texture(path: Path) -> np.ndarray:
    """The luminance (H, W) uint8 of the texture image at ``path``, row 0 at the top.

    Raises:
        TextureReadError: an image that cannot be read.
    """
    path = Path(path)
    if path.suffix.lower() == ".exr":
        return exr_luminance(read_exr_linear(path))
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            image.load()
            return luminance_image(image)
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise TextureReadError(f"is not a readable image ({e})") from None
