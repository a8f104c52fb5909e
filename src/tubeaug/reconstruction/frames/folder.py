"""A :class:`~tubeaug.reconstruction.frames.renderer.FrameRenderer` from a reconstruction folder.

The texture of a reconstruction is baked from the registered demonstration images at their SfM
poses after the Sim3 alignment (world frame I, T_IC, OpenCV camera), with the flight's
intrinsics. A reconstruction's output folder holds all three, and the mesh:

* ``frames.npz`` (when present; see ``docs/reconstruction.md``): ``images`` (N, H, W) uint8,
  ``intrinsics`` (3, 3), ``poses`` (N, 4, 4) (NaN where unregistered), ``registered`` (N,);
* otherwise what the stages already write: ``sparse.npz`` (``poses``, ``registered``: the
  aligned SfM poses), ``colmap/images/00000.png ...`` (the input images, lossless, in input
  order) and ``colmap/sparse/0/cameras.bin`` (COLMAP's PINHOLE camera, whose principal point is
  OpenCV's + 0.5 px);
* ``mesh/reconstruction.obj`` (+ MTL + texture): the mesh, for the depths and the fill.

Only registered frames are used.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.reconstruction.frames.renderer import FrameRenderConfig, FrameRenderer, FrameSet
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.base import ViewRenderer
from tubeaug.vision.worlds.meshfile import load_mesh_world
from tubeaug.vision.worlds.world import World, WorldConfig

FRAMES_FILE = "frames.npz"
MESH_FILE = Path("mesh") / "reconstruction.obj"
#: COLMAP camera models with a pinhole K: model id -> parameter count.
_PINHOLE_MODELS = {0: 3, 1: 4}  # SIMPLE_PINHOLE (f, cx, cy), PINHOLE (fx, fy, cx, cy)


def _need(path: Path, what: str) -> Path:
    if not path.is_file():
        raise ConfigError("frames_render.folder", f"{path} does not exist ({what}); is this a "
                                                  "finished reconstruction folder?")
    return path


def colmap_intrinsics(path: Path) -> tuple[np.ndarray, tuple[int, int]]:
    """K (3, 3), OpenCV convention, and (width, height) of the single camera of a COLMAP
    ``cameras.bin`` (PINHOLE or SIMPLE_PINHOLE; COLMAP's principal point is shifted by -0.5)."""
    data = _need(path, "the COLMAP camera").read_bytes()
    try:
        (count,) = struct.unpack_from("<Q", data, 0)
        require(count == 1, "frames_render.folder", f"{path} holds {count} cameras; the frames "
                                                    "must share one")
        _, model, width, height = struct.unpack_from("<iiQQ", data, 8)
        require(model in _PINHOLE_MODELS, "frames_render.folder",
                f"{path}: camera model {model} is not a pinhole (PINHOLE or SIMPLE_PINHOLE)")
        params = struct.unpack_from(f"<{_PINHOLE_MODELS[model]}d", data, 32)
    except struct.error:
        raise ConfigError("frames_render.folder", f"{path} is not a COLMAP cameras.bin "
                                                  "(truncated)") from None
    fx, fy, cx, cy = params if model == 1 else (params[0], params[0], params[1], params[2])
    k = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
    return k, (int(width), int(height))


def _read_png(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(_need(path, "a demonstration image")) as im:
        require(im.mode == "L", "frames_render.folder", f"{path} is not a grey image "
                                                        f"(mode {im.mode})")
        return np.asarray(im, dtype=np.uint8).copy()


def read_frames(folder: str | Path) -> FrameSet:
    """The registered frames of a reconstruction folder, with their aligned SfM poses.

    Raises:
        ConfigError: a file is missing or inconsistent (naming it), or no frame is registered.
    """
    folder = Path(folder)
    packed = folder / FRAMES_FILE
    if packed.is_file():
        with np.load(packed) as z:
            images, k, poses = z["images"], z["intrinsics"], z["poses"]
            registered = z["registered"].astype(bool)
    else:
        with np.load(_need(folder / "sparse.npz", "the SfM poses")) as z:
            poses, registered = z["poses"], z["registered"].astype(bool)
        k, size = colmap_intrinsics(folder / "colmap" / "sparse" / "0" / "cameras.bin")
        images = np.zeros((len(poses), size[1], size[0]), np.uint8)
        for i in np.flatnonzero(registered):
            im = _read_png(folder / "colmap" / "images" / f"{i:05d}.png")
            require(im.shape == images.shape[1:], "frames_render.folder",
                    f"image {i} is {im.shape[1]} x {im.shape[0]}, the camera "
                    f"{size[0]} x {size[1]}")
            images[i] = im
    require(registered.shape == (len(poses),) and len(images) == len(poses),
            "frames_render.folder", f"{folder}: {len(images)} images, {len(poses)} poses and "
                                    f"{registered.shape} registration flags do not match")
    require(bool(registered.any()), "frames_render.folder",
            f"{folder}: no image is registered")
    return FrameSet(images[registered], k, poses[registered])


def reconstruction_mesh(folder: str | Path) -> World:
    """The textured mesh of a reconstruction folder (``mesh/reconstruction.obj``)."""
    path = _need(Path(folder) / MESH_FILE, "the reconstruction's mesh")
    return load_mesh_world(WorldConfig(source=str(path)))


def load_frame_renderer(folder: str | Path, camera: CameraConfig | None = None,
                        cfg: FrameRenderConfig | None = None,
                        fill: ViewRenderer | None = None) -> FrameRenderer:
    """A FrameRenderer of a reconstruction folder's mesh and registered frames (the fill, by
    default, the GL renderer of the same mesh with its baked texture)."""
    return FrameRenderer(reconstruction_mesh(folder), read_frames(folder), camera, cfg, fill)
