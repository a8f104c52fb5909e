"""The entry point: images and estimated poses of one flight in, a textured mesh and a report out.

Stages (each timed, each resumable, see :mod:`tubeaug.reconstruction.stages`), one function
each, taking and returning typed values:

1. :func:`sparse_stage` (``sfm``): SIFT, sequential matching, incremental mapping, Sim3 to the
   estimated centres (``colmap/``, ``sparse.npz``);
2. :func:`stereo_stage` (``stereo``): SGBM depth maps of rectified pairs (``depth.npz``);
3. :func:`surface_stage` (``surface``): TSDF fusion, marching cubes, clean-up, decimation
   (``surface.npz``); then :func:`check_coverage` checks the coverage of the flight footprint
   before any mesh file is written;
4. :func:`texture_stage` (``texture``): UV atlas and baking, written as OBJ + MTL + PNG
   (``mesh/``);
5. :func:`evaluate_mesh` (always rerun; cheap), then :func:`build_report`: ``report.json``,
   ``report.md``, ``contact_sheet.png``.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_dir, write_json
from tubeaug.reconstruction import evaluate as ev
from tubeaug.reconstruction.config import ReconstructionConfig
from tubeaug.reconstruction.fusion import SurfaceMesh, clean_and_simplify, fuse
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.report import ReconstructionReport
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
    CentreErrors,
    GeometricErrors,
    ReportFiles,
    SfmSummary,
    StageSeconds,
    StagesResumed,
    StereoSummary,
    SurfaceSummary,
    TextureSummary,
    ViewComparison,
)
from tubeaug.reconstruction.texture import TexturedMesh, bake, uv_atlas
from tubeaug.reconstruction.views import compare_views
from tubeaug.vision.camera.pinhole import camera_poses
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj, load_mesh_world
from tubeaug.vision.worlds.world import World, WorldConfig

MESH_STEM = "reconstruction"


def set_threads(n: int) -> None:
    """Threads of OpenCV and Open3D in this process (pycolmap takes them per call); Open3D's
    informational messages off (they go to stdout, which ``--json`` keeps for the result)."""
    import cv2
    import open3d as o3d

    cv2.setNumThreads(n)
    o3d.utility.set_max_threads(n)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Warning)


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


@dataclass(frozen=True)
class Measured:
    """What :func:`evaluate_mesh` measured (None: its inputs were not given)."""

    centre: CentreErrors | None
    geometry: GeometricErrors | None
    views: ViewComparison | None
    files: ReportFiles
    seconds: float


def check_input(images: FlightImages, cfg: ReconstructionConfig) -> None:
    """Raise ConfigError unless ``images`` is a FlightImages of at least ``cfg.min_images``."""
    require(isinstance(images, FlightImages), "images", "must be a FlightImages record")
    if len(images) < cfg.min_images:
        raise ConfigError("images", f"{len(images)} images are too few for structure from "
                                    f"motion; need at least min_images = {cfg.min_images} "
                                    "overlapping views")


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


def _true_world(evaluation: EvaluationInputs | None) -> World | None:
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
                     mesh: SurfaceMesh) -> tuple[TextureSummary, list[str]]:
    cfg = ws.cfg
    uv = uv_atlas(mesh, cfg.texture, cfg.num_threads)
    tex = bake(mesh, uv, images.images, sparse.poses, sparse.registered, images.intrinsics,
               cfg.texture, cfg.fusion.voxel_m, ws.progress("texture", "images baked"))
    with atomic_dir(ws.out / "mesh") as tmp:
        export_obj(_textured_world(tex), tmp, MESH_STEM)
    return TextureSummary(cfg.texture.size, tex.seen_fraction, int(tex.on_mesh.sum())), ["mesh"]


def texture_stage(ws: Workspace, images: FlightImages, sparse: SparseModel, mesh: SurfaceMesh,
                  key: str) -> tuple[StageResult[TextureSummary], World]:
    """The surface textured from the images, written as OBJ + MTL + PNG and read back."""
    result = ws.store.run("texture", key, partial(_texture_outputs, ws, images, sparse, mesh),
                          TextureSummary)
    return result, load_mesh_world(WorldConfig(source=str(mesh_path(ws.out))))


def evaluate_mesh(ws: Workspace, images: FlightImages, sparse: SparseModel, mesh: SurfaceMesh,
                  recon: World, true_world: World | None, evaluation: EvaluationInputs | None
                  ) -> Measured:
    """Camera-centre errors (with true poses), geometric errors (and a true world), photometric
    errors and the contact sheet (and evaluation inputs)."""
    t0 = time.perf_counter()
    k, true_poses = images.intrinsics, images.poses_true
    centre = geometry = views = sheet = None
    if true_poses is not None:
        centre = ev.centre_errors(sparse.poses, sparse.registered, true_poses)
    if true_world is not None and true_poses is not None:
        geometry = ev.geometric_errors(mesh, true_world.vertices, true_world.faces, true_poses,
                                       k, images.size)
    if evaluation is not None and true_world is not None:
        demo = (true_poses, k, images.size) if true_poses is not None else None
        views, path = compare_views(recon, true_world, evaluation, ws.out / "contact_sheet.png",
                                    demo)
        sheet = path.name
    ws.store.log(f"evaluation: done in {time.perf_counter() - t0:.1f} s")
    return Measured(centre, geometry, views, ReportFiles(contact_sheet=sheet),
                    time.perf_counter() - t0)


def build_report(ws: Workspace, images: FlightImages, sparse: SparseModel,
                 stages: tuple[StageResult[SfmSummary], StageResult[StereoSummary],
                               StageResult[SurfaceSummary], StageResult[TextureSummary]],
                 coverage: Coverage, recon: World, measured: Measured,
                 started: tuple[float, float]) -> ReconstructionReport:
    """The report of a finished reconstruction; ``started`` = (perf_counter, load average)
    at the start of the call."""
    sfm, stereo, surface, texture = stages
    geometry, views = measured.geometry, measured.views
    return ReconstructionReport(
        out_dir=str(ws.out), mesh=str(mesh_path(ws.out)), images=len(images),
        registered=int(sparse.registered.sum()),
        registered_fraction=float(sparse.registered.mean()),
        camera_centre_error_median_m=None if measured.centre is None else measured.centre.median_m,
        camera_centre_error_max_m=None if measured.centre is None else measured.centre.max_m,
        triangles=int(recon.n_triangles), texture_size=int(texture.info.texture_size),
        texture_seen_fraction=float(texture.info.texture_seen_fraction),
        coverage=coverage.fraction, footprint_source=coverage.source,
        stage_seconds=StageSeconds(sfm.seconds, stereo.seconds, surface.seconds,
                                   texture.seconds, measured.seconds),
        resumed=StagesResumed(*(s.resumed for s in stages)),
        total_seconds=time.perf_counter() - started[0],
        sfm=sfm.info, stereo=stereo.info, surface=surface.info, files=measured.files,
        load_average=(started[1], os.getloadavg()[0]),
        accuracy_median_m=None if geometry is None else geometry.accuracy_median_m,
        accuracy_p90_m=None if geometry is None else geometry.accuracy_p90_m,
        completeness=None if geometry is None else geometry.completeness,
        completeness_tolerance_m=None if geometry is None else geometry.completeness_tolerance_m,
        reference_views=None if views is None else views.reference,
        tube_views=None if views is None else views.tube)


def reconstruct(images: FlightImages, cfg: ReconstructionConfig | None = None,
                out_dir: str | Path = "reconstruction",
                evaluation: EvaluationInputs | None = None) -> ReconstructionReport:
    """Reconstruct a textured mesh of the scene the flight's images show.

    Args:
        images: the images, intrinsics and estimated poses (true poses only for the report).
        cfg: the stages' settings (default ReconstructionConfig()).
        out_dir: output folder; a rerun with equal inputs and settings resumes there.
        evaluation: reference states, tube half-widths, policy camera and true world for the
            report (optional: without it coverage uses the demonstration's own footprint).

    Returns:
        The report (also written as ``report.json`` / ``report.md`` in ``out_dir``).

    Raises:
        ConfigError: too few images, too little texture to register, a failed alignment, no
            consistent depth, or a mesh that covers less than ``fusion.min_coverage`` of the
            flight footprint (raised before the mesh is written).
    """
    cfg = cfg if cfg is not None else ReconstructionConfig()
    check_input(images, cfg)
    started = (time.perf_counter(), os.getloadavg()[0])
    set_threads(cfg.num_threads)
    ws = Workspace(Path(out_dir), StageStore(Path(out_dir), cfg.progress), cfg)
    keys = StageKeys.of(images, cfg)
    sfm, sparse = sparse_stage(ws, images, keys.sfm)
    stereo = stereo_stage(ws, images, sparse, keys.stereo)
    surface, mesh = surface_stage(ws, keys.surface)
    true_world = _true_world(evaluation)
    coverage = check_coverage(mesh, images, evaluation, true_world, cfg)
    texture, recon = texture_stage(ws, images, sparse, mesh, keys.texture)
    measured = evaluate_mesh(ws, images, sparse, mesh, recon, true_world, evaluation)
    report = build_report(ws, images, sparse, (sfm, stereo, surface, texture), coverage, recon,
                          measured, started)
    report.write(ws.out)
    write_json(ws.out / "stages" / "footprint.json",
               {"points": coverage.points, "source": coverage.source})
    return report
