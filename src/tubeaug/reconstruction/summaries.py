"""Typed summaries of what each stage made and what the evaluation measured.

Each record is a frozen dataclass written and read through :mod:`tubeaug.io` (``write_json`` /
``read_json`` / ``from_dict``): the stage records ``stages/<name>.json`` hold one of the stage
summaries, ``report.json`` holds all of them (see
:class:`~tubeaug.reconstruction.report.ReconstructionReport`). Field names are the JSON keys, so
the files of earlier runs read back unchanged. Lengths are metres, times seconds, fractions in
[0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from tubeaug.reconstruction.config import SfmMode


@dataclass(frozen=True)
class Sim3Fit:
    """The similarity that aligned the SfM model to the estimated camera centres.

    Attributes:
        scale: its scale (model units to metres).
        inliers: registered centres within the RANSAC threshold.
        residual_median_m, residual_max_m: distance of the aligned centres to the estimated
            ones [m] (median, max over the registered images).
    """

    scale: float
    inliers: int
    residual_median_m: float
    residual_max_m: float


@dataclass(frozen=True)
class SfmSummary:
    """The structure-from-motion stage (``stages/sfm.json``, the report's ``sfm``).

    Attributes:
        mode: ``"mapping"`` or ``"triangulation"`` (see :class:`~.config.SfmConfig`).
        features_median: median SIFT features per image.
        registered: images with a recovered pose; registered_fraction: of all images.
        points: triangulated sparse points.
        reprojection_error_px: mean reprojection error of the model [px].
        sim3_scale, sim3_inliers, sim3_residual_median_m, sim3_residual_max_m: the alignment to
            the estimated centres (:class:`Sim3Fit`); None in triangulation mode (no Sim3).
    """

    mode: SfmMode
    features_median: float
    registered: int
    registered_fraction: float
    points: int
    reprojection_error_px: float
    sim3_scale: float | None = None
    sim3_inliers: int | None = None
    sim3_residual_median_m: float | None = None
    sim3_residual_max_m: float | None = None


@dataclass(frozen=True)
class StereoSummary:
    """The stereo stage: ``pairs`` depth maps, ``valid_depth_fraction`` of their pixels with a
    depth."""

    pairs: int
    valid_depth_fraction: float


@dataclass(frozen=True)
class SurfaceSummary:
    """The surface stage (TSDF fusion, marching cubes, clean-up, decimation).

    Attributes:
        triangles_marching_cubes: triangles of the fused surface before clean-up.
        components_dropped, components_kept: connected components under / over the minimum area.
        triangles, vertices: of the decimated mesh.
        area_m2: its surface area [m^2].
    """

    triangles_marching_cubes: int
    components_dropped: int
    components_kept: int
    triangles: int
    vertices: int
    area_m2: float


@dataclass(frozen=True)
class TextureSummary:
    """The texture stage: side of the square texture ``texture_size`` [texels], the fraction of
    its mesh texels some image saw (``texture_seen_fraction``) and their count
    (``texture_mesh_texels``)."""

    texture_size: int
    texture_seen_fraction: float
    texture_mesh_texels: int


@dataclass(frozen=True)
class CentreErrors:
    """Distances of the registered images' aligned camera centres to the true ones [m]."""

    median_m: float
    max_m: float


@dataclass(frozen=True)
class GeometricErrors:
    """The mesh against the true surface.

    Attributes:
        accuracy_median_m, accuracy_p90_m: distance of points sampled on the mesh to the true
            surface [m] (median, 90th percentile).
        completeness: fraction of the seen true surface within ``completeness_tolerance_m`` [m]
            of the mesh.
    """

    accuracy_median_m: float
    accuracy_p90_m: float
    completeness: float
    completeness_tolerance_m: float


@dataclass(frozen=True)
class ViewErrors:
    """Grey-level errors of policy-camera views of the mesh against the true world's.

    Attributes:
        mae_grey: mean absolute grey-level difference over all pixels (0..255).
        mae_grey_nonwhite: the same over the pixels where the mesh is not empty (None when
            every pixel is white).
        white_fraction: fraction of white (255: no surface) pixels in the mesh's views;
            white_fraction_true: in the true world's.
        views: views compared.
        white_fraction_seen_by_demo: fraction of pixels white although some demonstration
            image saw the true surface behind them (None without true demonstration poses).
    """

    mae_grey: float
    mae_grey_nonwhite: float | None
    white_fraction: float
    white_fraction_true: float
    views: int
    white_fraction_seen_by_demo: float | None = None


@dataclass(frozen=True)
class ViewComparison:
    """Photometric errors along the reference and at tube samples (None: no tube given)."""

    reference: ViewErrors
    tube: ViewErrors | None


@dataclass(frozen=True)
class StageSeconds:
    """Wall time of each stage [s] (of the run that produced it, when resumed)."""

    sfm: float
    stereo: float
    surface: float
    texture: float
    evaluation: float


@dataclass(frozen=True)
class StagesResumed:
    """Per resumable stage, whether a finished earlier run was reused."""

    sfm: bool
    stereo: bool
    surface: bool
    texture: bool


@dataclass(frozen=True)
class ReportFiles:
    """Files written beside the mesh, relative to the output folder (``contact_sheet``: None
    without a true world to compare against)."""

    report_json: str = "report.json"
    report_md: str = "report.md"
    contact_sheet: str | None = None


#: How the mesh was made: ``"mapping"`` (incremental mapping aligned to the estimated poses),
#: ``"triangulation"`` (the estimated poses held fixed; points, stereo, TSDF) or ``"priors"``
#: (a floor plane and walls at the estimated poses' measured or assumed places, textured by
#: projecting the images).
PathName = Literal["mapping", "triangulation", "priors"]


@dataclass(frozen=True)
class PlaneSource:
    """Where one prior surface was placed and why.

    Attributes:
        name: ``"floor"``, ``"wall -x"``, ``"wall +x"``, ``"wall -y"`` or ``"wall +y"``.
        position_m: its height (the floor, z) or coordinate (a wall, x or y) [m, world frame].
        source: ``"sparse points"`` (measured) or ``"assumed"`` (the configured height, or
            the margin outside the flight's bounds).
        points: sparse points it was measured from (0 when assumed).
    """

    name: str
    position_m: float
    source: str
    points: int


@dataclass(frozen=True)
class PriorSummary:
    """The geometric priors of the ``"priors"`` path (:mod:`~.priors`).

    Attributes:
        planes: the floor and the four walls, each with where it came from.
        wall_height_m: the walls' height above the floor [m].
        sparse_points: triangulated points available to measure them.
        image_contrast: median over the images of their 1st-99th percentile grey spread.
    """

    planes: tuple[PlaneSource, ...]
    wall_height_m: float
    sparse_points: int
    image_contrast: float


@dataclass(frozen=True)
class PathSummary:
    """Which reconstruction path made the mesh (``path.json``) and why the earlier ones were
    left.

    Attributes:
        path: the path taken (:data:`PathName`).
        reasons: one line per path tried and left, in order (empty for ``"mapping"``).
        priors: the priors, on the ``"priors"`` path.
        features_median: the images' median SIFT features, when the mapping path counted them
            (kept so that a rerun, which does not retry the mapping, reports them too).
    """

    path: PathName
    reasons: tuple[str, ...] = ()
    priors: PriorSummary | None = None
    features_median: float | None = None
