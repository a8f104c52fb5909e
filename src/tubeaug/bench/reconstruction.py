"""Timing benchmark: the default reconstruction's stages and the written mesh's render rate.

``run`` flies the default demonstration, reconstructs it (stage times from the report) and then
renders the written mesh at the policy camera's 64 x 64 through
:class:`tubeaug.vision.render.renderer.Renderer` (one process, all views in one batched call) and a
:class:`tubeaug.vision.render.pool.RendererPool` of ``workers`` processes, on states drawn like
tube-augmented samples (:func:`tubeaug.bench.render.sample_states`); the procedural true room
(12 triangles) is measured alongside as the reference rate. Rates are medians over ``repeats``;
the machine's load average is recorded since other work on a shared machine slows every number.
As with any spawn-started pool, a script calling ``run`` must guard its entry point with
``if __name__ == "__main__":``.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from tubeaug.bench.render import sample_states
from tubeaug.experiments.demo_flight import DemoConfig, demonstration_images
from tubeaug.reconstruction.config import ReconstructionConfig
from tubeaug.reconstruction.pipeline import reconstruct
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.pool import RendererPool
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import load_mesh_world
from tubeaug.vision.worlds.world import World, WorldConfig


def render_rates(world: World | WorldConfig, n_views: int = 4096, workers: int = 2,
                 repeats: int = 3, size: int = 64, seed: int = 0) -> dict[str, float]:
    """Images per second of ``world`` at size x size: batched in one process, and pooled."""
    cam = CameraConfig().with_size(size)
    poses = camera_poses(sample_states(n_views, seed), cam)
    batched, pooled = [], []
    with Renderer(world, cam) as rend, RendererPool(world, cam, workers) as pool:
        rend.render(poses[:256])
        pool.render(poses[:256])
        for _ in range(repeats):
            t0 = time.perf_counter()
            rend.render(poses)
            batched.append(n_views / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            pool.render(poses)
            pooled.append(n_views / (time.perf_counter() - t0))
    return {f"images_per_s_{size}_batched": float(np.median(batched)),
            f"images_per_s_{size}_pooled": float(np.median(pooled))}


def run(out_dir: str | Path | None = None, demo: DemoConfig | None = None,
        cfg: ReconstructionConfig | None = None, n_views: int = 4096, workers: int = 2,
        repeats: int = 3) -> dict:
    """Reconstruct the default demonstration and time it; returns a flat dict of numbers.

    Args:
        out_dir: output folder (a temporary one when None; a finished one is resumed, and then
            the stage times are those of the run that produced them).
        demo: which demonstration (default DemoConfig()).
        cfg: reconstruction settings (default ReconstructionConfig()).
        n_views, workers, repeats: render-rate measurement.
    """
    tmp = None
    if out_dir is None:
        tmp = tempfile.TemporaryDirectory()
        out_dir = tmp.name
    try:
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        flight, evaluation = demonstration_images(demo)
        demo_s = time.perf_counter() - t0
        rep = reconstruct(flight, cfg, Path(out_dir), evaluation)
        result: dict = {"demo_flight_and_images_s": demo_s, "load_avg_1min_start": load0}
        stage_seconds = dataclasses.asdict(rep.stage_seconds)
        result.update({f"stage_{k}_s": v for k, v in stage_seconds.items()})
        result["reconstruction_s"] = sum(stage_seconds.values())
        result["triangles"] = rep.triangles
        for name in ("registered_fraction", "camera_centre_error_median_m", "coverage",
                     "accuracy_median_m", "completeness"):
            result[name] = getattr(rep, name)
        for group in ("reference_views", "tube_views"):
            views = getattr(rep, group)
            for k, v in (dataclasses.asdict(views) if views is not None else {}).items():
                result[f"{group}_{k}"] = v
        mesh = load_mesh_world(WorldConfig(source=rep.mesh))
        result.update(render_rates(mesh, n_views, workers, repeats))
        true = {f"true_room_{k}": v for k, v in render_rates(build_world(WorldConfig()), n_views,
                                                              workers, repeats).items()}
        result.update(true)
        result["load_avg_1min_end"] = os.getloadavg()[0]
        return result
    finally:
        if tmp is not None:
            tmp.cleanup()


if __name__ == "__main__":  # pragma: no cover - manual runs
    import json
    import sys

    print(json.dumps(run(sys.argv[1] if len(sys.argv) > 1 else None), indent=2))
