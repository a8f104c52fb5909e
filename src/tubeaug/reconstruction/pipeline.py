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

The stage functions are in :mod:`~.steps`. When incremental mapping cannot register the images
(:class:`~.sfm.RegistrationError`), stages 1-3 are replaced by the fallback of
:mod:`~.fallback` (triangulation at the estimated poses, or a floor plane and walls); the path
taken is ``path.json`` (:class:`~.summaries.PathSummary`, :func:`read_path`).
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path

from tubeaug.errors import ConfigError, require
from tubeaug.io import read_json, write_json
from tubeaug.reconstruction import evaluate as ev
from tubeaug.reconstruction.config import ReconstructionConfig
from tubeaug.reconstruction.fallback import left_mapping, record_route, without_mapping
from tubeaug.reconstruction.fusion import SurfaceMesh
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.report import ReconstructionReport
from tubeaug.reconstruction.sfm import RegistrationError, SparseModel
from tubeaug.reconstruction.stages import StageResult, StageStore, chain_key
from tubeaug.reconstruction.steps import (
    Coverage,
    StageKeys,
    Workspace,
    check_coverage,
    mesh_path,
    sparse_stage,
    stereo_stage,
    surface_stage,
    texture_stage,
    true_world_of,
)
from tubeaug.reconstruction.summaries import (
    CentreErrors,
    GeometricErrors,
    PathSummary,
    ReportFiles,
    SfmSummary,
    StageSeconds,
    StagesResumed,
    StereoSummary,
    SurfaceSummary,
    TextureSummary,
    ViewComparison,
)
from tubeaug.reconstruction.views import compare_views
from tubeaug.vision.worlds.world import World

PATH_FILE = "path.json"  # the reconstruction path taken (a PathSummary)

@dataclass(frozen=True)
class Measured:
    """What :func:`evaluate_mesh` measured (None: its inputs were not given)."""

    centre: CentreErrors | None
    geometry: GeometricErrors | None
    views: ViewComparison | None
    files: ReportFiles
    seconds: float


def set_threads(n: int) -> None:
    """Threads of OpenCV and Open3D in this process (pycolmap takes them per call); Open3D's
    informational messages off (they go to stdout, which ``--json`` keeps for the result)."""
    import cv2
    import open3d as o3d

    cv2.setNumThreads(n)
    o3d.utility.set_max_threads(n)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Warning)


def check_input(images: FlightImages, cfg: ReconstructionConfig) -> None:
    """Raise ConfigError unless ``images`` is a FlightImages of at least ``cfg.min_images``."""
    require(isinstance(images, FlightImages), "images", "must be a FlightImages record")
    if len(images) < cfg.min_images:
        raise ConfigError("images", f"{len(images)} images are too few for structure from "
                                    f"motion; need at least min_images = {cfg.min_images} "
                                    "overlapping views")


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


def falls_back(cfg: ReconstructionConfig) -> bool:
    """Whether a registration failure falls back to the estimated poses (mapping mode with
    ``fallback.enabled``; in triangulation mode the estimated poses are used already)."""
    return cfg.fallback.enabled and cfg.sfm.mode == "mapping"


def read_path(out_dir: str | Path) -> PathSummary | None:
    """The path record of a reconstruction folder (None: written before paths were
    recorded, which was always ``"mapping"``)."""
    path = Path(out_dir) / PATH_FILE
    return read_json(path, PathSummary) if path.is_file() else None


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

    When incremental mapping cannot register the images, the reconstruction falls back to the
    estimated poses (triangulation, or geometric priors; :mod:`~.fallback`); the path taken
    and why is ``path.json`` (:func:`read_path`) and a table of ``report.md``.

    Raises:
        ConfigError: too few images, images without any contrast, a failed alignment (the
            estimated poses contradict the images), no consistent depth on the mapping path,
            or a mesh that covers less than ``fusion.min_coverage`` of the flight footprint
            (raised before the mesh is written); with ``fallback.enabled = False`` also too
            little texture to register.
    """
    cfg = cfg if cfg is not None else ReconstructionConfig()
    check_input(images, cfg)
    started = (time.perf_counter(), os.getloadavg()[0])
    set_threads(cfg.num_threads)
    ws = Workspace(Path(out_dir), StageStore(Path(out_dir), cfg.progress), cfg)
    keys = StageKeys.of(images, cfg)
    true_world = true_world_of(evaluation)
    path = PathSummary("mapping")
    texture_key = keys.texture
    earlier = left_mapping(ws, images) if falls_back(cfg) else None
    try:
        if earlier is not None:  # an earlier run of these inputs left the mapping path
            raise RegistrationError("images", earlier.reasons[0].removeprefix("mapping: "),
                                    earlier.features_median)
        sfm, sparse = sparse_stage(ws, images, keys.sfm)
    except RegistrationError as err:
        if not falls_back(cfg):
            raise
        ws.store.log(f"stage sfm: {err}; falling back to the estimated poses"
                     + (" (as an earlier run of these inputs did)" if earlier else ""))
        fb = without_mapping(ws, images, evaluation, true_world, err.reason,
                             err.features_median)
        record_route(ws, images, fb.path)
        sfm, stereo, surface, sparse = fb.sfm, fb.stereo, fb.surface, fb.sparse
        mesh, coverage, path, texture_key = fb.mesh, fb.coverage, fb.path, fb.texture_key
        ws.store.log(f"reconstruction path: {path.path}")
    else:
        stereo = stereo_stage(ws, images, sparse, keys.stereo)
        surface, mesh = surface_stage(ws, keys.surface)
        coverage = check_coverage(mesh, images, evaluation, true_world, cfg)
    texture_cfg = cfg.texture
    if path.path != "mapping":  # the estimated poses: the sharp weighting (FallbackConfig)
        texture_cfg = dataclasses.replace(cfg.texture,
                                          weight_power=cfg.fallback.texture_weight_power)
        texture_key = chain_key(texture_key, f"weight_power={texture_cfg.weight_power!r}")
    texture, recon = texture_stage(ws, images, sparse, mesh, texture_key, texture_cfg)
    measured = evaluate_mesh(ws, images, sparse, mesh, recon, true_world, evaluation)
    report = build_report(ws, images, sparse, (sfm, stereo, surface, texture), coverage, recon,
                          measured, started)
    report.write(ws.out, path)
    write_json(ws.out / PATH_FILE, path)
    write_json(ws.out / "stages" / "footprint.json",
               {"points": coverage.points, "source": coverage.source})
    return report
