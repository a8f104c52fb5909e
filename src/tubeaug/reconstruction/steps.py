"""The resumable stages of a reconstruction, one function each, and the coverage check.

Each stage function runs its step through the workspace's :class:`~.stages.StageStore` (so a
finished stage with an unchanged key is resumed) and returns its typed summary with the data the
next stage needs: :func:`sparse_stage` (``sfm``: ``colmap/``, ``sparse.npz``),
:func:`stereo_stage` (``depth.npz``), :func:`surface_stage` (``surface.npz``),
:func:`texture_stage` (``mesh/``). :func:`check_coverage` checks a surface's coverage of the
flight footprint before any mesh file is written. :mod:`~.pipeline` strings them together,
:mod:`~.fallback` when incremental mapping cannot register the images.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from tubeaug.errors import ConfigError
from tubeaug.io import atomic_dir
from tubeaug.reconstruction import evaluate as ev
from tubeaug.reconstruction.config import ReconstructionConfig, TextureConfig
from tubeaug.reconstruction.fusion import SurfaceMesh, clean_and_simplify, fuse
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.sfm import SparseModel, run_sfm
from tubeaug.reconstruction.stages import (
    Progress,
    StageResult,
    StageStore,
    chain_key,
    load_npz,
    save_npz,
)
from tubeaug.reconstruction.stereo import DepthMaps, depth_maps
from tubeaug.reconstruction.summaries import (
    SfmSummary,
    StereoSummary,
    SurfaceSummary,
    TextureSummary,
)
from tubeaug.reconstruction.texture import TexturedMesh, bake, uv_atlas
from tubeaug.vision.camera.pinhole import camera_poses
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj, load_mesh_world
from tubeaug.vision.worlds.world import World, WorldConfig

MESH_STEM = "reconstruction"


@dataclass(frozen=True)
class Workspace:
    """Where the stages run: the output folder, its stage records, the settings."""

    out: Path
    store: StageStore
    cfg: ReconstructionConfig

    def progress(self, stage: str, what: str) -> Progress:
        """A progress callback logging a line at each quarter of ``stage``'s work."""
        t0 = time.perf_counter()
        marks: set[int] = set()

        def report(done: int, total: int) -> None:
            q = (4 * done) // max(total, 1)
            if q not in marks and q > 0:
                marks.add(q)
                self.store.log(f"stage {stage}: {done}/{total} {what} "
                               f"({time.perf_counter() - t0:.1f} s)")

        return report


@dataclass(frozen=True)
class StageKeys:
    """Each stage's key: a digest of the input and of the settings of it and every earlier
    stage, so a changed setting reruns its stage and the later ones."""

    sfm: str
    stereo: str
    surface: str
    texture: str

    @classmethod
    def of(cls, images: FlightImages, cfg: ReconstructionConfig) -> StageKeys:
        """The keys of reconstructing ``images`` with ``cfg``."""
        sfm = chain_key(images.fingerprint(), cfg.digest("sfm", "min_images"))
        stereo = chain_key(sfm, cfg.digest("stereo"))
        surface = chain_key(stereo, cfg.digest("fusion"))
        return cls(sfm, stereo, surface, chain_key(surface, cfg.digest("texture")))


@dataclass(frozen=True)
class Coverage:
    """The mesh's coverage of the flight footprint on the floor.

    Attributes:
        fraction: covered footprint points / footprint points.
        points: footprint grid points.
        source: ``"reference"`` or ``"demonstration"`` (see :func:`flight_footprint`).
    """

    fraction: float
    points: int
    source: str


def _sfm_outputs(ws: Workspace, images: FlightImages) -> tuple[SfmSummary, list[str]]:
    with atomic_dir(ws.out / "colmap") as work:
        model = run_sfm(images, ws.cfg.sfm, work, ws.cfg.num_threads)
        save_npz(ws.out / "sparse.npz", poses=model.poses, registered=model.registered,
                 points=model.points)
    return model.info, ["colmap", "sparse.npz"]


def sparse_stage(ws: Workspace, images: FlightImages, key: str
                 ) -> tuple[StageResult[SfmSummary], SparseModel]:
    """Structure from motion (or its earlier run's ``sparse.npz``): the registered poses."""
    result = ws.store.run("sfm", key, partial(_sfm_outputs, ws, images), SfmSummary)
    z = load_npz(ws.out / "sparse.npz")
    return result, SparseModel(z["poses"], z["registered"].astype(bool), z["points"],
                               result.info)


def _stereo_outputs(ws: Workspace, images: FlightImages, sparse: SparseModel
                    ) -> tuple[StereoSummary, list[str]]:
    d = depth_maps(images.images, sparse.poses, sparse.registered, images.intrinsics,
                   ws.cfg.stereo, ws.progress("stereo", "pairs"))
    if len(d) == 0:
        raise ConfigError("stereo.baseline_m", f"no stereo pair of registered images has a "
                                               f"baseline in {ws.cfg.stereo.baseline_m} m")
    save_npz(ws.out / "depth.npz", depth=d.depth, intrinsics=d.intrinsics, poses=d.poses,
             pairs=d.pairs)
    return StereoSummary(len(d), float(np.mean(d.depth > 0))), ["depth.npz"]


def stereo_stage(ws: Workspace, images: FlightImages, sparse: SparseModel, key: str
                 ) -> StageResult[StereoSummary]:
    """Depth maps of stereo pairs of the registered images (``depth.npz``)."""
    return ws.store.run("stereo", key, partial(_stereo_outputs, ws, images, sparse),
                        StereoSummary)


def _surface_outputs(ws: Workspace) -> tuple[SurfaceSummary, list[str]]:
    z = load_npz(ws.out / "depth.npz")
    dm = DepthMaps(z["depth"], z["intrinsics"], z["poses"], z["pairs"])
    raw = fuse(dm, ws.cfg.fusion, ws.progress("surface", "depth maps fused"))
    mesh, info = clean_and_simplify(raw, ws.cfg.fusion)
    save_npz(ws.out / "surface.npz", vertices=mesh.vertices, faces=mesh.faces)
    return info, ["surface.npz"]


def surface_stage(ws: Workspace, key: str) -> tuple[StageResult[SurfaceSummary], SurfaceMesh]:
    """The depth maps fused into one decimated, untextured surface."""
    result = ws.store.run("surface", key, partial(_surface_outputs, ws), SurfaceSummary)
    z = load_npz(ws.out / "surface.npz")
    return result, SurfaceMesh(z["vertices"], z["faces"])


def true_world_of(evaluation: EvaluationInputs | None) -> World | None:
    if evaluation is None or evaluation.true_world is None:
        return None
    w = evaluation.true_world
    return w if isinstance(w, World) else build_world(w)


def flight_footprint(flight: FlightImages, evaluation: EvaluationInputs | None,
                     true_world: World | None, grid_m: float) -> tuple[np.ndarray, str]:
    """Floor points (G, 3) of the coverage footprint and which views defined it."""
    floor_z = evaluation.floor_z if evaluation is not None else 0.0
    bounds = true_world.bounds[:, :2].astype(float) if true_world is not None else None
    if evaluation is not None:
        cam = evaluation.policy_camera
        poses = camera_poses(evaluation.reference, cam)
        return ev.footprint(poses, cam.intrinsics, (cam.width, cam.height), floor_z, grid_m,
                            bounds), "reference"
    return ev.footprint(flight.poses_estimated, flight.intrinsics, flight.size, floor_z, grid_m,
                        bounds), "demonstration"


def check_coverage(mesh: SurfaceMesh, images: FlightImages, evaluation: EvaluationInputs | None,
                   true_world: World | None, cfg: ReconstructionConfig) -> Coverage:
    """The surface's coverage of the flight footprint.

    Raises:
        ConfigError: it covers less than ``cfg.fusion.min_coverage`` (before any mesh file).
    """
    points, source = flight_footprint(images, evaluation, true_world, cfg.coverage_grid_m)
    cov = ev.coverage(mesh, points, cfg.coverage_tolerance_m)
    if cov < cfg.fusion.min_coverage:
        raise ConfigError("fusion.min_coverage", f"the reconstructed surface covers {cov:.1%} "
                                                 f"of the {source} footprint on the floor "
                                                 f"({len(points)} grid points), less than "
                                                 f"{cfg.fusion.min_coverage:.0%}; no mesh was "
                                                 "written")
    return Coverage(cov, len(points), source)


def mesh_path(out: Path) -> Path:
    """The written OBJ of a reconstruction in folder ``out``."""
    return out / "mesh" / f"{MESH_STEM}.obj"


def _textured_world(mesh: TexturedMesh) -> World:
    n = len(mesh.vertices)
    return World(mesh.vertices.astype(np.float32), mesh.faces, mesh.uv.astype(np.float32),
                 np.zeros(n, np.int32), np.ones(n, np.float32), (mesh.texture,), MESH_STEM)


def _texture_outputs(ws: Workspace, images: FlightImages, sparse: SparseModel,
                     mesh: SurfaceMesh, texture: TextureConfig
                     ) -> tuple[TextureSummary, list[str]]:
    cfg = ws.cfg
    uv = uv_atlas(mesh, texture, cfg.num_threads)
    tex = bake(mesh, uv, images.images, sparse.poses, sparse.registered, images.intrinsics,
               texture, cfg.fusion.voxel_m, ws.progress("texture", "images baked"))
    with atomic_dir(ws.out / "mesh") as tmp:
        export_obj(_textured_world(tex), tmp, MESH_STEM)
    return TextureSummary(cfg.texture.size, tex.seen_fraction, int(tex.on_mesh.sum())), ["mesh"]


def texture_stage(ws: Workspace, images: FlightImages, sparse: SparseModel, mesh: SurfaceMesh,
                  key: str, texture: TextureConfig | None = None
                  ) -> tuple[StageResult[TextureSummary], World]:
    """The surface textured from the images (with ``texture``, default the configuration's),
    written as OBJ + MTL + PNG and read back; ``key`` must cover ``texture``."""
    texture = texture if texture is not None else ws.cfg.texture
    result = ws.store.run("texture", key,
                          partial(_texture_outputs, ws, images, sparse, mesh, texture),
                          TextureSummary)
    return result, load_mesh_world(WorldConfig(source=str(mesh_path(ws.out))))
