"""Renderer throughput: our moderngl/EGL renderer against pybullet's camera, in one process.

Measured on the same views of the default room (poses drawn like tube-augmented samples: inside
the flight box, tilts up to 0.6 rad, so walls come into view), at 64 x 64 and 128 x 128:

- ``images_per_s_<size>_single``: one view per ``render`` call (a closed loop);
- ``images_per_s_<size>_batched``: all views in one call, one process (layered layout), and
  ``images_per_s_<size>_batched_tiles`` with the tiled-viewport layout;
- ``images_per_s_<size>_pooled``: all views through a ``RendererPool`` of ``workers`` processes;
- ``images_per_s_<size>_batched_lit`` and ``_single_lit``: the same views of the room lit by
  the example lighting ``lamps_and_window`` (four lamps and a sun, shadow maps), measured
  interleaved with the unlit ones; ``lit_vs_unlit_batched_<size>``: their ratio;
- ``pybullet_images_per_s_<size>``: the same poses through ``pybullet.getCameraImage``
  (DIRECT mode, TinyRenderer, the room exported as textured OBJs, same view and projection
  matrices, texture-only lighting, no segmentation mask, RGB converted to grey);
- ``speedup_vs_pybullet``: pooled / pybullet at 64 x 64 (``speedup_batched_vs_pybullet``: one
  process); ``ncc_vs_pybullet_64``: mean normalised cross-correlation of the two renderers'
  images (a check that both drew the same scene; pybullet does not mipmap, so it aliases).

Rates are medians over ``repeats`` runs, interleaved so that a load change on a shared machine
hits every method alike; ``load_avg_1min_start``/``_end`` record the machine's load and
``measured_cpu_share_start``/``_end`` the CPU time as many busy processes as the machine has
logical CPUs actually got per second of wall time (2.0 on an idle 2-core machine; a measured
share, not a core count): a pool cannot beat one process when it is ~1.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.vision.camera.formation import (
    RealCamera,
    constant_velocity_states,
    subframe_offsets,
)
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses, opengl_matrices
from tubeaug.vision.camera.rectify import PolicyView
from tubeaug.vision.onboard.config import CameraModelConfig
from tubeaug.vision.render.pool import RendererPool
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.lights import named_lighting
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj
from tubeaug.vision.worlds.world import World, WorldConfig

if TYPE_CHECKING:
    from multiprocessing.queues import Queue

SIZES = (64, 128)


def sample_states(n: int, seed: int = 0) -> np.ndarray:
    """n linear states (n, 8) in the flight box, tilts uniform in +-0.6 rad."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n, 8))
    x[:, 0] = rng.uniform(-4.5, 4.5, n)
    x[:, 1] = rng.uniform(-2.5, 2.5, n)
    x[:, 2] = rng.uniform(0.5, 3.0, n)
    x[:, 6:] = rng.uniform(-0.6, 0.6, (n, 2))
    return x


def _burn(seconds: float, queue: Queue[float]) -> None:
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        pass
    queue.put(time.process_time() - c0)


def measured_cpu_share(n: int | None = None, seconds: float = 0.5) -> float:
    """CPU seconds that n busy processes get per wall second (default n: the logical CPUs), a
    measure of how much of the machine a job gets now (cores x their free share), not a count
    of cores (:func:`tubeaug.machine.available_cores`)."""
    import multiprocessing as mp

    n = n or os.cpu_count() or 1
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_burn, args=(seconds, queue)) for _ in range(n)]
    for p in procs:
        p.start()
    used = sum(queue.get() for _ in procs)
    for p in procs:
        p.join()
    return used / seconds


def _rate(fn: Callable[[np.ndarray], object], poses: np.ndarray) -> float:
    """Views per second of fn(poses)."""
    t0 = time.perf_counter()
    fn(poses)
    return len(poses) / (time.perf_counter() - t0)


def _one_by_one(renderer: Renderer) -> Callable[[np.ndarray], None]:
    def render(poses: np.ndarray) -> None:
        for i in range(len(poses)):
            renderer.render(poses[i:i + 1])

    return render


class PybulletCamera:
    """The world in a pybullet DIRECT client, one textured body per texture."""

    def __init__(self, world: World, camera: CameraConfig, directory: Path) -> None:
        import pybullet as p
        from PIL import Image

        self.p = p
        self.camera = camera
        self.client = p.connect(p.DIRECT)
        for g in sorted(set(world.layer.tolist())):
            faces = world.faces[world.layer[world.faces[:, 0]] == g]
            used = np.unique(faces)
            remap = np.full(len(world.vertices), -1, np.int32)
            remap[used] = np.arange(len(used))
            tex = world.textures[g] if g >= 0 else np.full((4, 4), 255, np.uint8)
            part = World(world.vertices[used], remap[faces], world.uv[used],
                         np.zeros(len(used), np.int32), world.shade[used], (tex,))
            obj = export_obj(part, directory / f"part{g + 1}", "part")
            png = obj.parent / "part_1.png"
            Image.open(png).convert("RGB").save(png)  # pybullet's loader wants colour
            shape = p.createVisualShape(p.GEOM_MESH, fileName=str(obj),
                                        physicsClientId=self.client)
            body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=shape,
                                     physicsClientId=self.client)
            p.changeVisualShape(body, -1, rgbaColor=[1, 1, 1, 1],
                                textureUniqueId=p.loadTexture(str(png),
                                                              physicsClientId=self.client),
                                physicsClientId=self.client)

    def render(self, poses: np.ndarray) -> np.ndarray:
        """Grey images (B, H, W) uint8 of poses T_IC (B, 4, 4), same matrices as ours."""
        p, cam = self.p, self.camera
        flip = np.diag([1.0, -1.0, 1.0, 1.0])  # pybullet returns row 0 at the top itself
        out = np.empty((len(poses), cam.height, cam.width), np.uint8)
        weights = np.array([0.299, 0.587, 0.114])
        for i, pose in enumerate(poses):
            view, proj = opengl_matrices(pose, cam)
            _, _, rgba, _, _ = p.getCameraImage(
                cam.width, cam.height, viewMatrix=view.T.reshape(-1).tolist(),
                projectionMatrix=(flip @ proj).T.reshape(-1).tolist(),
                renderer=p.ER_TINY_RENDERER, flags=p.ER_NO_SEGMENTATION_MASK,
                lightAmbientCoeff=1.0, lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0,
                shadow=0, physicsClientId=self.client)
            rgb = np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4)[..., :3]
            out[i] = np.round(rgb @ weights).astype(np.uint8)
        return out

    def close(self) -> None:
        self.p.disconnect(physicsClientId=self.client)


def _ncc(a: np.ndarray, b: np.ndarray) -> float:
    a = a.reshape(len(a), -1).astype(float)
    b = b.reshape(len(b), -1).astype(float)
    a = (a - a.mean(1, keepdims=True)) / (a.std(1, keepdims=True) + 1e-9)
    b = (b - b.mean(1, keepdims=True)) / (b.std(1, keepdims=True) + 1e-9)
    return float(np.mean(np.mean(a * b, axis=1)))


def run(n_views: int = 4096, workers: int = 2, repeats: int = 5, n_single: int = 500,
        n_pybullet: int = 200, threads_per_worker: int | None = 1, seed: int = 0) -> dict:
    """Images per second of each way of rendering, and the speed-up over pybullet.

    Args:
        n_views: views per batched/pooled measurement.
        workers: processes of the pool.
        repeats: measurements per method (the median is reported).
        n_single: views rendered one per call.
        n_pybullet: views rendered through pybullet per repeat.
        threads_per_worker: llvmpipe threads per pool worker (None: Mesa's default).
        seed: seed of the sampled states.
    """
    result: dict[str, float] = {"load_avg_1min_start": os.getloadavg()[0],
                                "measured_cpu_share_start": measured_cpu_share(),
                                "cpu_count": float(os.cpu_count() or 0),
                                "n_views": float(n_views), "workers": float(workers)}
    world = build_world(WorldConfig())
    x = sample_states(n_views, seed)
    for size in SIZES:
        cam = CameraConfig().with_size(size)
        poses = camera_poses(x, cam)
        rates: dict[str, list[float]] = {k: [] for k in ("single", "batched", "tiles", "pooled",
                                                          "pybullet", "lit", "lit_single")}
        lit_world = dataclasses.replace(world, lighting=named_lighting("lamps_and_window"))
        with Renderer(world, cam) as rend, Renderer(world, cam, layout="tiles") as tiles, \
                Renderer(lit_world, cam) as lit, \
                RendererPool(world, cam, workers, threads_per_worker=threads_per_worker) as pool, \
                tempfile.TemporaryDirectory() as tmp:
            pyb = PybulletCamera(world, cam, Path(tmp))
            ours = rend.render(poses)  # warm-up (shader compilation, first allocations)
            tiles.render(poses[:256])
            lit.render(poses)
            pool.render(poses)
            theirs = pyb.render(poses[:n_pybullet])
            if size == 64:
                result["ncc_vs_pybullet_64"] = _ncc(ours[:n_pybullet], theirs)
            single = _one_by_one(rend)
            for _ in range(repeats):
                rates["batched"].append(_rate(rend.render, poses))
                rates["tiles"].append(_rate(tiles.render, poses))
                rates["pooled"].append(_rate(pool.render, poses))
                rates["single"].append(_rate(single, poses[:n_single]))
                rates["lit"].append(_rate(lit.render, poses))
                rates["lit_single"].append(_rate(_one_by_one(lit), poses[:n_single]))
                rates["pybullet"].append(_rate(pyb.render, poses[:n_pybullet]))
            pyb.close()
        med = {k: float(np.median(v)) for k, v in rates.items()}
        result[f"images_per_s_{size}_single"] = med["single"]
        result[f"images_per_s_{size}_batched"] = med["batched"]
        result[f"images_per_s_{size}_batched_tiles"] = med["tiles"]
        result[f"images_per_s_{size}_pooled"] = med["pooled"]
        result[f"images_per_s_{size}_batched_lit"] = med["lit"]
        result[f"images_per_s_{size}_single_lit"] = med["lit_single"]
        result[f"lit_vs_unlit_batched_{size}"] = med["lit"] / med["batched"]
        result[f"pybullet_images_per_s_{size}"] = med["pybullet"]
        result[f"speedup_vs_pybullet_{size}"] = med["pooled"] / med["pybullet"]
        if size == 64:
            result["speedup_vs_pybullet"] = med["pooled"] / med["pybullet"]
            result["speedup_batched_vs_pybullet"] = med["batched"] / med["pybullet"]
    result.update(run_camera(world, repeats=repeats, seed=seed))
    result["load_avg_1min_end"] = os.getloadavg()[0]
    result["measured_cpu_share_end"] = measured_cpu_share()
    return result


def run_camera(world: World, n_views: int = 256, repeats: int = 5, subframes: int = 4,
               seed: int = 0) -> dict[str, float]:
    """Images/s of the main job's camera (the shipped ``downward_wide`` camera file: 320 x 240,
    distortion, vignetting, noise) beside the ideal pinhole of the sensor's size, one process,
    interleaved: ``camera_ideal_images_per_s`` (render only), ``camera_full_images_per_s``
    (the wide render + remap + sensor, one sub-frame), ``camera_full_blur_images_per_s``
    (``subframes`` sub-frame renders per frame), ``camera_full_cost_vs_ideal`` (ideal rate /
    full rate), ``camera_policy_view_images_per_s`` (raw frame -> 64 x 64 policy input)."""
    model = CameraModelConfig("downward_wide").load()
    real = RealCamera(model)
    ideal_cam = CameraConfig(fov_deg=real.render_camera.fov_deg, width=model.lens.width,
                             height=model.lens.height)
    x = sample_states(n_views, seed)
    view = PolicyView(model.lens, CameraConfig())
    rates: dict[str, list[float]] = {k: [] for k in ("ideal", "full", "blur", "view")}
    with Renderer(world, ideal_cam) as ideal, Renderer(world, real.render_camera) as wide:
        poses = camera_poses(x, real.render_camera)
        offsets = subframe_offsets(np.full(n_views, model.sensor.exposure_s), subframes)
        sub = camera_poses(constant_velocity_states(x, offsets).reshape(-1, 8),
                           real.render_camera)
        shape = (n_views, subframes, real.render_camera.height, real.render_camera.width)

        def full(p: np.ndarray) -> np.ndarray:
            return real.expose(wide.render(p), np.random.default_rng(seed))[0]

        def blur(p: np.ndarray) -> np.ndarray:
            return real.expose(wide.render(sub).reshape(shape), np.random.default_rng(seed))[0]

        frames = full(poses)  # warm-up
        ideal.render(poses)
        for _ in range(repeats):
            rates["ideal"].append(_rate(ideal.render, poses))
            rates["full"].append(_rate(full, poses))
            rates["blur"].append(_rate(blur, poses))
            rates["view"].append(_rate(lambda _p: view(frames), poses))
    med = {k: float(np.median(v)) for k, v in rates.items()}
    return {"camera_ideal_images_per_s": med["ideal"], "camera_full_images_per_s": med["full"],
            "camera_full_blur_images_per_s": med["blur"], "camera_subframes": float(subframes),
            "camera_full_cost_vs_ideal": med["ideal"] / med["full"],
            "camera_full_blur_cost_vs_ideal": med["ideal"] / med["blur"],
            "camera_policy_view_images_per_s": med["view"]}


def run_world(world: WorldConfig, n_views: int = 4096, workers: int = 2, repeats: int = 5,
              threads_per_worker: int | None = 1, seed: int = 0) -> dict:
    """Images/s at 64x64 (batched in one process, pooled over ``workers``) of ``world`` (e.g. a
    reconstructed mesh) and of the default room, interleaved in one run, and their ratio.

    The CPU rasteriser's cost grows with the triangle count, so a mesh renders slower than the
    12-triangle room; the ratio says by how much on this machine whatever its load.
    """
    result: dict = {"world": world.source, "load_avg_1min_start": os.getloadavg()[0],
                    "n_views": float(n_views), "workers": float(workers)}
    cam = CameraConfig()
    poses = camera_poses(sample_states(n_views, seed), cam)
    worlds = {"world": build_world(world), "room": build_world(WorldConfig())}
    result["triangles"] = float(worlds["world"].n_triangles)
    rates: dict[str, list[float]] = {f"{w}_{k}": [] for w in worlds for k in ("batched", "pooled")}
    rends = {w: Renderer(wd, cam) for w, wd in worlds.items()}
    pools = {w: RendererPool(wd, cam, workers, threads_per_worker=threads_per_worker)
             for w, wd in worlds.items()}
    try:
        for w in worlds:  # warm-up
            rends[w].render(poses)
            pools[w].render(poses)
        for _ in range(repeats):
            for w in worlds:
                rates[f"{w}_batched"].append(_rate(rends[w].render, poses))
                rates[f"{w}_pooled"].append(_rate(pools[w].render, poses))
    finally:
        for r in rends.values():
            r.close()
        for p in pools.values():
            p.close()
    for k, v in rates.items():
        result[f"images_per_s_64_{k}"] = float(np.median(v))
    result["world_vs_room_pooled"] = (result["images_per_s_64_world_pooled"]
                                      / result["images_per_s_64_room_pooled"])
    result["load_avg_1min_end"] = os.getloadavg()[0]
    return result


#: The wide camera of the lit-world measurement (~130 deg, as the chain's raw frames).
WIDE_CAMERA = CameraConfig(fov_deg=130.0, width=360, height=280)


def run_lighting(n_narrow: int = 2048, n_wide: int = 256, repeats: int = 5, seed: int = 0
                 ) -> dict[str, float]:
    """Images/s of the default room unlit and lit by ``lamps_and_window``, interleaved, in one
    process: ``lighting_<cam>_unlit``, ``lighting_<cam>_lit`` and ``lighting_<cam>_cost`` (unlit
    rate / lit rate, what light costs a view) for <cam> ``64`` (64 x 64 batched, ``n_narrow``
    views) and ``wide`` (:data:`WIDE_CAMERA`, ``n_wide`` views); medians of ``repeats``."""
    world = build_world(WorldConfig())
    lit_world = dataclasses.replace(world, lighting=named_lighting("lamps_and_window"))
    x = sample_states(max(n_narrow, n_wide), seed)
    result: dict[str, float] = {"load_avg_1min_start": os.getloadavg()[0]}
    for name, cam, n in (("64", CameraConfig(), n_narrow), ("wide", WIDE_CAMERA, n_wide)):
        poses = camera_poses(x[:n], cam)
        rates: dict[str, list[float]] = {"unlit": [], "lit": []}
        with Renderer(world, cam) as unlit, Renderer(lit_world, cam) as lit:
            unlit.render(poses)  # warm-up
            lit.render(poses)
            for _ in range(repeats):
                rates["unlit"].append(_rate(unlit.render, poses))
                rates["lit"].append(_rate(lit.render, poses))
        med = {k: float(np.median(v)) for k, v in rates.items()}
        result[f"lighting_{name}_unlit"] = med["unlit"]
        result[f"lighting_{name}_lit"] = med["lit"]
        result[f"lighting_{name}_cost"] = med["unlit"] / med["lit"]
    result["load_avg_1min_end"] = os.getloadavg()[0]
    return result


if __name__ == "__main__":  # pragma: no cover - manual runs
    import json

    print(json.dumps(run(), indent=2))
