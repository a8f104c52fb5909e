"""The reconstruction when incremental mapping cannot register the images.

A texture-poor room (a plain floor, a striped pitch) gives SIFT too few features, or too few
verified matches, for incremental mapping to register the flight's images
(:class:`~tubeaug.reconstruction.sfm.RegistrationError`). The flight still has its images and
its ESTIMATED poses, so instead of stopping the reconstruction falls back, in order:

1. **triangulation**: the estimated poses held fixed, points triangulated from whatever features
   match (``fallback.min_features`` instead of ``sfm.min_features``), stereo depth and TSDF
   fusion as on the mapping path. Its surface is kept when it covers at least
   ``fallback.min_surface_coverage`` of the flight footprint.
2. **priors**: otherwise a floor plane and four walls (:mod:`~.priors`), placed from the
   triangulated points where they exist and from the stated assumptions where they do not,
   textured by projecting the images onto them at the estimated poses (the texture stage of
   every path).

The path taken and why each earlier one was left is a :class:`~.summaries.PathSummary`
(``path.json``, and the report's Markdown). Images of no contrast at all (nothing to texture
with) remain one error (:func:`~.priors.require_content`), as does a surface that covers too
little of the footprint (:func:`~.steps.check_coverage`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from tubeaug.errors import ConfigError
from tubeaug.reconstruction import evaluate as ev
from tubeaug.reconstruction.fusion import SurfaceMesh
from tubeaug.reconstruction.priors import prior_surfaces, require_content
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.sfm import SparseModel
from tubeaug.reconstruction.stages import StageResult, chain_key, save_npz
from tubeaug.reconstruction.steps import (
    Coverage,
    StageKeys,
    Workspace,
    check_coverage,
    flight_footprint,
    sparse_stage,
    stereo_stage,
    surface_stage,
)
from tubeaug.reconstruction.summaries import (
    PathSummary,
    PriorSummary,
    SfmSummary,
    StereoSummary,
    SurfaceSummary,
)
from tubeaug.vision.worlds.world import World

ROUTE = "route"  # the stage record that says the mapping path was left (skipped on a rerun)
PRIORS_FILE = "priors.npz"  # the prior surfaces (vertices, faces), beside surface.npz


@dataclass(frozen=True, eq=False)
class Fallback:
    """What the fallback made: the path, the stages' results, the surface to texture.

    Attributes:
        path: the path taken and why.
        sfm, stereo, surface: the stages' results (placeholders where a stage did not run:
            no points, no stereo pairs).
        sparse: the poses the texture is baked with (the ESTIMATED ones) and the points.
        mesh: the surface to texture.
        coverage: its coverage of the flight footprint.
        texture_key: the texture stage's key.
    """

    path: PathSummary
    sfm: StageResult[SfmSummary]
    stereo: StageResult[StereoSummary]
    surface: StageResult[SurfaceSummary]
    sparse: SparseModel
    mesh: SurfaceMesh
    coverage: Coverage
    texture_key: str


def route_key(images: FlightImages, ws: Workspace) -> str:
    """The key of the route record: the input, the SfM and the fallback settings."""
    return chain_key(images.fingerprint(), ws.cfg.digest("sfm", "min_images", "fallback"),
                     ROUTE)


def left_mapping(ws: Workspace, images: FlightImages) -> PathSummary | None:
    """The route of an earlier run of these inputs that left the mapping path, or None."""
    done = ws.store.finished(ROUTE, route_key(images, ws), PathSummary)
    return None if done is None else done.info


def _coverage(mesh: SurfaceMesh, images: FlightImages, evaluation: EvaluationInputs | None,
              true_world: World | None, ws: Workspace) -> float:
    points, _ = flight_footprint(images, evaluation, true_world, ws.cfg.coverage_grid_m)
    return ev.coverage(mesh, points, ws.cfg.coverage_tolerance_m)


def without_mapping(ws: Workspace, images: FlightImages, evaluation: EvaluationInputs | None,
                    true_world: World | None, mapping_reason: str,
                    features_median: float | None = None) -> Fallback:
    """Triangulation at the estimated poses, or the priors (see the module docstring).

    Args:
        ws: the workspace (its ``cfg.sfm.mode`` is ``"mapping"``).
        images: the flight.
        evaluation, true_world: for the footprint (as on the mapping path).
        mapping_reason: why mapping failed (the RegistrationError's message).
        features_median: the images' median SIFT features, when mapping counted them.

    Raises:
        ConfigError: images without contrast; a floor not below the cameras; a surface that
            covers less than ``fusion.min_coverage`` of the footprint.
    """
    fb = ws.cfg.fallback
    contrast = require_content(images.images, fb)
    reasons = [f"mapping: {mapping_reason}"]
    cfg = dataclasses.replace(ws.cfg, sfm=dataclasses.replace(
        ws.cfg.sfm, mode="triangulation", min_features=fb.min_features))
    tws = dataclasses.replace(ws, cfg=cfg)
    keys = StageKeys.of(images, cfg)
    sparse: SparseModel | None = None
    sfm: StageResult[SfmSummary] | None = None
    stereo: StageResult[StereoSummary] | None = None
    try:
        sfm, sparse = sparse_stage(tws, images, keys.sfm)
        stereo = stereo_stage(tws, images, sparse, keys.stereo)
        surface, mesh = surface_stage(tws, keys.surface)
        covered = _coverage(mesh, images, evaluation, true_world, ws)
        if covered >= fb.min_surface_coverage:
            path = PathSummary("triangulation", tuple(reasons), None, features_median)
            return Fallback(path, sfm, stereo, surface, sparse, mesh,
                            check_coverage(mesh, images, evaluation, true_world, ws.cfg),
                            keys.texture)
        reasons.append(f"triangulation: the stereo surface covers {covered:.1%} of the flight "
                       f"footprint, less than fallback.min_surface_coverage = "
                       f"{fb.min_surface_coverage:.0%}")
    except ConfigError as err:
        reasons.append(f"triangulation: {err}")
    return _priors(ws, images, evaluation, true_world, (sfm, stereo), sparse, tuple(reasons),
                   (contrast, features_median))


def _priors(ws: Workspace, images: FlightImages, evaluation: EvaluationInputs | None,
            true_world: World | None,
            ran: tuple[StageResult[SfmSummary] | None, StageResult[StereoSummary] | None],
            sparse: SparseModel | None, reasons: tuple[str, ...],
            measured: tuple[float, float | None]) -> Fallback:
    """The floor and walls at the estimated poses, as the surface stage's output."""
    fb, n = ws.cfg.fallback, len(images)
    sfm, stereo = ran
    points = sparse.points if sparse is not None else np.zeros((0, 3))
    mesh, planes = prior_surfaces(points, images.poses_estimated[:, :3, 3], fb)
    key = chain_key(route_key(images, ws), "priors",
                    "" if sfm is None else sfm.key)
    poses = SparseModel(np.array(images.poses_estimated), np.ones(n, bool), points,
                        sfm.info if sfm is not None else
                        SfmSummary("triangulation", measured[1] or 0.0, n, 1.0, 0, 0.0))

    def outputs() -> tuple[SurfaceSummary, list[str]]:
        save_npz(ws.out / PRIORS_FILE, vertices=mesh.vertices, faces=mesh.faces)
        written = [PRIORS_FILE]
        if sfm is None:  # no triangulation: the poses the texture is baked with
            save_npz(ws.out / "sparse.npz", poses=poses.poses, registered=poses.registered,
                     points=poses.points)
            written.append("sparse.npz")
        return SurfaceSummary(0, 0, len(planes), len(mesh.faces), len(mesh.vertices),
                              mesh.area_m2), written

    surface = ws.store.run("priors", key, outputs, SurfaceSummary)
    coverage = check_coverage(mesh, images, evaluation, true_world, ws.cfg)
    path = PathSummary("priors", reasons, PriorSummary(planes, fb.wall_height_m, len(points),
                                                       measured[0]), measured[1])
    sfm_result = sfm if sfm is not None else StageResult("sfm", poses.info, 0.0, False, key)
    if stereo is None:
        stereo = StageResult("stereo", StereoSummary(0, 0.0), 0.0, False, key)
    return Fallback(path, sfm_result, stereo, surface, poses, mesh, coverage,
                    chain_key(key, ws.cfg.digest("texture")))


def record_route(ws: Workspace, images: FlightImages, path: PathSummary) -> None:
    """Record that these inputs left the mapping path (a rerun goes straight to the fallback)."""
    ws.store.run(ROUTE, route_key(images, ws), lambda: (path, []), PathSummary)
