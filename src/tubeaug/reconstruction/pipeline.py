"""The entry point: images and estimated poses of one flight in, a textured mesh and a report out.

Stages (each timed, each resumable, see :mod:`tubeaug.reconstruction.stages`):

1. ``sfm``: SIFT, sequential matching, incremental mapping, Sim3 to the estimated centres
   (``colmap/``, ``sparse.npz``);
2. ``stereo``: SGBM depth maps of rectified pairs (``depth.npz``);
3. ``surface``: TSDF fusion, marching cubes, clean-up, decimation (``surface.npz``); then the
   coverage of the flight footprint is checked before any mesh file is written;
4. ``texture``: UV atlas and baking, written as OBJ + MTL + PNG (``mesh/``);
5. the evaluation (always rerun; cheap): ``report.json``, ``report.md``, ``contact_sheet.png``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.reconstruction import evaluate as ev
from tubeaug.reconstruction.config import ReconstructionConfig
from tubeaug.reconstruction.fusion import SurfaceMesh, clean_and_simplify, fuse
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.report import ReconstructionReport
from tubeaug.reconstruction.sfm import run_sfm
from tubeaug.reconstruction.stages import (
    Progress,
    StageStore,
    atomic_path,
    chain_key,
    load_npz,
    save_json,
    save_npz,
)
from tubeaug.reconstruction.stereo import DepthMaps, depth_maps
from tubeaug.reconstruction.texture import TexturedMesh, bake, uv_atlas
from tubeaug.reconstruction.views import compare_views
from tubeaug.vision.camera import camera_poses
from tubeaug.vision.loader import build_world
from tubeaug.vision.meshfile import export_obj, load_mesh_world
from tubeaug.vision.world import World, WorldConfig

MESH_STEM = "reconstruction"


def set_threads(n: int) -> None:
    """Threads of OpenCV and Open3D in this process (pycolmap takes them per call); Open3D's
    informational messages off (they go to stdout, which ``--json`` keeps for the result)."""
    import cv2
    import open3d as o3d

    cv2.setNumThreads(n)
    o3d.utility.set_max_threads(n)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Warning)


def _progress(store: StageStore, stage: str, what: str) -> Progress:
    t0 = time.perf_counter()
    marks: set[int] = set()

    def report(done: int, total: int) -> None:
        q = (4 * done) // max(total, 1)
        if q not in marks and q > 0:
            marks.add(q)
            store.log(f"stage {stage}: {done}/{total} {what} ({time.perf_counter() - t0:.1f} s)")

    return report


def _true_world(evaluation: EvaluationInputs | None) -> World | None:
    if evaluation is None or evaluation.true_world is None:
        return None
    w = evaluation.true_world
    return w if isinstance(w, World) else build_world(w)


def flight_footprint(flight: FlightImages, evaluation: EvaluationInputs | None,
                     true_world: World | None, grid_m: float) -> tuple[np.ndarray, str]:
    """Floor points of the coverage footprint and which views defined it."""
    floor_z = evaluation.floor_z if evaluation is not None else 0.0
    bounds = true_world.bounds[:, :2].astype(float) if true_world is not None else None
    if evaluation is not None:
        cam = evaluation.policy_camera
        poses = camera_poses(evaluation.reference, cam)
        return ev.footprint(poses, cam.intrinsics, (cam.width, cam.height), floor_z, grid_m,
                            bounds), "reference"
    return ev.footprint(flight.poses_estimated, flight.intrinsics, flight.size, floor_z, grid_m,
                        bounds), "demonstration"


def _textured_world(mesh: TexturedMesh) -> World:
    n = len(mesh.vertices)
    return World(mesh.vertices.astype(np.float32), mesh.faces, mesh.uv.astype(np.float32),
                 np.zeros(n, np.int32), np.ones(n, np.float32), (mesh.texture,), MESH_STEM)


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
    require(isinstance(images, FlightImages), "images", "must be a FlightImages record")
    if len(images) < cfg.min_images:
        raise ConfigError("images", f"{len(images)} images are too few for structure from "
                                    f"motion; need at least min_images = {cfg.min_images} "
                                    "overlapping views")
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    set_threads(cfg.num_threads)
    out = Path(out_dir)
    store = StageStore(out, cfg.progress)
    threads = cfg.num_threads
    k = images.intrinsics

    def sfm_stage() -> tuple[dict, list[str]]:
        with atomic_path(out / "colmap") as work:
            model = run_sfm(images, cfg.sfm, work, threads)
            save_npz(out / "sparse.npz", poses=model.poses, registered=model.registered,
                     points=model.points)
        return model.info, ["colmap", "sparse.npz"]

    key = chain_key(images.fingerprint(), cfg.digest("sfm", "min_images"))
    sfm = store.run("sfm", key, sfm_stage)
    sparse = load_npz(out / "sparse.npz")
    poses, registered = sparse["poses"], sparse["registered"].astype(bool)

    def stereo_stage() -> tuple[dict, list[str]]:
        d = depth_maps(images.images, poses, registered, k, cfg.stereo,
                       _progress(store, "stereo", "pairs"))
        if len(d) == 0:
            raise ConfigError("stereo.baseline_m", f"no stereo pair of registered images has a "
                                                   f"baseline in {cfg.stereo.baseline_m} m")
        save_npz(out / "depth.npz", depth=d.depth, intrinsics=d.intrinsics, poses=d.poses,
                 pairs=d.pairs)
        valid = float(np.mean(d.depth > 0))
        return {"pairs": len(d), "valid_depth_fraction": valid}, ["depth.npz"]

    key = chain_key(key, cfg.digest("stereo"))
    stereo = store.run("stereo", key, stereo_stage)

    def surface_stage() -> tuple[dict, list[str]]:
        z = load_npz(out / "depth.npz")
        dm = DepthMaps(z["depth"], z["intrinsics"], z["poses"], z["pairs"])
        raw = fuse(dm, cfg.fusion, _progress(store, "surface", "depth maps fused"))
        mesh, info = clean_and_simplify(raw, cfg.fusion)
        save_npz(out / "surface.npz", vertices=mesh.vertices, faces=mesh.faces)
        return info, ["surface.npz"]

    key = chain_key(key, cfg.digest("fusion"))
    surface = store.run("surface", key, surface_stage)
    z = load_npz(out / "surface.npz")
    mesh = SurfaceMesh(z["vertices"], z["faces"])

    true_world = _true_world(evaluation)
    points, source = flight_footprint(images, evaluation, true_world, cfg.coverage_grid_m)
    cov = ev.coverage(mesh, points, cfg.coverage_tolerance_m)
    if cov < cfg.fusion.min_coverage:
        raise ConfigError("fusion.min_coverage", f"the reconstructed surface covers {cov:.1%} "
                                                 f"of the {source} footprint on the floor "
                                                 f"({len(points)} grid points), less than "
                                                 f"{cfg.fusion.min_coverage:.0%}; no mesh was "
                                                 "written")

    def texture_stage() -> tuple[dict, list[str]]:
        uv = uv_atlas(mesh, cfg.texture, threads)
        tex = bake(mesh, uv, images.images, poses, registered, k, cfg.texture,
                   cfg.fusion.voxel_m, _progress(store, "texture", "images baked"))
        with atomic_path(out / "mesh") as tmp:
            export_obj(_textured_world(tex), tmp, MESH_STEM)
        return {"texture_size": cfg.texture.size, "texture_seen_fraction": tex.seen_fraction,
                "texture_mesh_texels": int(tex.on_mesh.sum())}, ["mesh"]

    key = chain_key(key, cfg.digest("texture"))
    texture = store.run("texture", key, texture_stage)
    obj = out / "mesh" / f"{MESH_STEM}.obj"
    recon_world = load_mesh_world(WorldConfig(source=str(obj)))
    stages = {s.name: s for s in (sfm, stereo, surface, texture)}

    t_eval = time.perf_counter()
    fields: dict = {}
    if images.poses_true is not None:
        fields.update(ev.centre_errors(poses, registered, images.poses_true))
    files: dict = {}
    if true_world is not None and images.poses_true is not None:
        fields.update(ev.geometric_errors(mesh, true_world.vertices, true_world.faces,
                                          images.poses_true, k, images.size))
    if evaluation is not None and true_world is not None:
        demo = ((images.poses_true, k, images.size) if images.poses_true is not None else None)
        views, sheet = compare_views(recon_world, true_world, evaluation,
                                     out / "contact_sheet.png", demo)
        fields.update(views)
        files["contact_sheet"] = sheet.name
    store.log(f"evaluation: done in {time.perf_counter() - t_eval:.1f} s")
    stage_seconds = {n: s.seconds for n, s in stages.items()}
    stage_seconds["evaluation"] = time.perf_counter() - t_eval
    files.update({"report_json": "report.json", "report_md": "report.md"})
    report = ReconstructionReport(
        out_dir=str(out), mesh=str(obj), images=len(images), registered=int(registered.sum()),
        registered_fraction=float(registered.mean()),
        camera_centre_error_median_m=fields.pop("camera_centre_error_median_m", None),
        camera_centre_error_max_m=fields.pop("camera_centre_error_max_m", None),
        triangles=int(recon_world.n_triangles), texture_size=int(texture.info["texture_size"]),
        texture_seen_fraction=float(texture.info["texture_seen_fraction"]), coverage=cov,
        footprint_source=source, stage_seconds=stage_seconds,
        resumed={n: s.resumed for n, s in stages.items()},
        total_seconds=time.perf_counter() - t_start,
        sfm=sfm.info, stereo=stereo.info, surface=surface.info,
        files=files, load_average=(load0, os.getloadavg()[0]), **fields)
    report.write(out)
    save_json(out / "stages" / "footprint.json", {"points": len(points), "source": source})
    return report
