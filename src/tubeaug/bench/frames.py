"""Benchmark: views rendered from the demonstration's own frames against the baked texture.

On a finished reconstruction folder (mesh, SfM poses and images; see
:mod:`tubeaug.reconstruction.frames.folder`), policy views (64 x 64) are rendered at two sets of
states of the default demonstration's reference (the expert's noise-domain episode, seed 0):
``near`` (each reference state moved uniformly by up to ``near_m`` in position and ``near_rad``
in roll and pitch) and ``tube`` (uniform in the expert's tube box, as the reconstruction report's
tube views). Each set is rendered by :class:`~tubeaug.reconstruction.frames.renderer.FrameRenderer`
(``frames``), by the GL renderer of the reconstruction's baked texture (``baked``) and by the GL
renderer of the true room (``truth``); the grey-level mean absolute errors against the truth,
the sharpness ratio (mean absolute horizontal grey difference, against the truth's) and where
the frame renderer's pixels came from are reported, with its rate in views per wall second and
per CPU second (the machine is shared: the load average is recorded).

    python -m tubeaug.bench.frames --folder RECONSTRUCTION_DIR [--views 2048] [--threads 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from dataclasses import dataclass

import numpy as np

from tubeaug.experiments.demo_flight import DemoConfig, fly_demonstration
from tubeaug.reconstruction.frames.folder import load_frame_renderer, reconstruction_mesh
from tubeaug.reconstruction.frames.renderer import FrameRenderConfig
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import WorldConfig


@dataclass(frozen=True)
class ViewSetResult:
    """One set of states rendered three ways (grey levels 0..255).

    Attributes:
        name: ``"near"`` or ``"tube"``.
        views: views rendered.
        mae_frames: mean absolute error of the frame renderer against the true room (all pixels).
        mae_baked: the same for the baked-texture renderer of the reconstruction.
        mae_frames_where_from_frames: the frame renderer's error on the pixels it took from
            frames.
        mae_baked_nonwhite: the baked renderer's error where it is not white.
        sharpness_frames: mean |horizontal grey difference| of the frame renderer's views over
            the true room's (1: as sharp).
        sharpness_baked: the same for the baked renderer.
        from_frames: fraction of the pixels taken from frames.
        filled: fraction with a surface taken from the fill.
        empty: fraction with no surface (white).
        uncovered_views: views no frame covered (rendered wholly by the fill).
        views_per_s: frame-renderer views per wall second.
        views_per_cpu_s: frame-renderer views per CPU second of this process.
    """

    name: str
    views: int
    mae_frames: float
    mae_baked: float
    mae_frames_where_from_frames: float
    mae_baked_nonwhite: float
    sharpness_frames: float
    sharpness_baked: float
    from_frames: float
    filled: float
    empty: float
    uncovered_views: int
    views_per_s: float
    views_per_cpu_s: float


def _sharpness(images: np.ndarray) -> float:
    return float(np.abs(np.diff(images.astype(np.int16), axis=2)).mean())


def near_states(reference: np.ndarray, n: int, near_m: float, near_rad: float, seed: int
                ) -> np.ndarray:
    """n states (n, 8): random reference states moved uniformly by up to ``near_m`` [m] in
    position and ``near_rad`` [rad] in roll and pitch (velocities unchanged)."""
    rng = np.random.default_rng(seed)
    x = reference[rng.integers(0, len(reference), n)].copy()
    x[:, 0:3] += rng.uniform(-near_m, near_m, (n, 3))
    x[:, 6:8] += rng.uniform(-near_rad, near_rad, (n, 2))
    return x


def tube_box_states(reference: np.ndarray, half: np.ndarray, n: int, seed: int) -> np.ndarray:
    """n states (n, 8) uniform in the tube boxes (half-widths ``half``) of random reference
    states."""
    rng = np.random.default_rng(seed)
    base = reference[rng.integers(0, len(reference), n)]
    return base + rng.uniform(-1.0, 1.0, (n, 8)) * half


def run(folder: str, views: int = 2048, threads: int = 1, near_m: float = 0.2,
        near_rad: float = 0.05, seed: int = 0, world: WorldConfig | None = None
        ) -> list[ViewSetResult]:
    """Both view sets of reconstruction ``folder`` (see the module docstring)."""
    cam = CameraConfig()
    demo = fly_demonstration(DemoConfig())
    sets = {"near": near_states(demo.reference, views, near_m, near_rad, seed),
            "tube": tube_box_states(demo.reference, demo.tube_half_widths, views, seed)}
    cfg = FrameRenderConfig(on_uncovered="fill", threads=threads)
    out = []
    with load_frame_renderer(folder, cam, cfg) as frames, \
            Renderer(reconstruction_mesh(folder), cam) as baked, \
            Renderer(build_world(world or WorldConfig()), cam) as true:
        for name, x in sets.items():
            t0, c0 = time.perf_counter(), time.process_time()
            rendered = frames.render_views(camera_poses(x, cam))
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            img, stats, own = rendered.images, rendered.stats, rendered.from_frames
            b, t = baked.render_states(x), true.render_states(x)
            err = np.abs(img.astype(float) - t)
            berr = np.abs(b.astype(float) - t)
            out.append(ViewSetResult(
                name, len(x), float(err.mean()), float(berr.mean()), float(err[own].mean()),
                float(berr[b < 255].mean()), _sharpness(img) / _sharpness(t),
                _sharpness(b) / _sharpness(t), stats.frame_fraction, stats.fill_fraction,
                stats.empty_fraction, stats.uncovered_views, len(x) / wall, len(x) / cpu))
    return out


def main() -> None:
    """Command line: print the results as JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folder", required=True, help="a finished reconstruction folder")
    ap.add_argument("--views", type=int, default=2048)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    res = run(args.folder, args.views, args.threads)
    print(json.dumps({"load_average": os.getloadavg(), "threads": args.threads,
                      "sets": [dataclasses.asdict(r) for r in res]}, indent=2))


if __name__ == "__main__":
    main()
