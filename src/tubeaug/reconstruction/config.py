"""Configuration of the reconstruction, one frozen record per stage."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Literal

from tubeaug.errors import require

SfmMode = Literal["mapping", "triangulation"]
SFM_MODES: tuple[str, ...] = ("mapping", "triangulation")


@dataclass(frozen=True)
class SfmConfig:
    """Sparse structure from motion (pycolmap, CPU) and the alignment to the estimated poses.

    Attributes:
        mode: ``"mapping"``: incremental mapping recovers all poses, then a similarity transform
            (Sim3) aligns them to the estimated camera centres; ``"triangulation"``: the
            estimated poses are held fixed and only points are triangulated (no Sim3).
        first_octave: SIFT's first octave; -1 upsamples the image twice (more features, a
            somewhat better alignment, a slower stage; ``docs/reconstruction.md``), 0 works on
            the image as it is.
        max_features: most SIFT features per image.
        peak_threshold: SIFT's contrast threshold (lower: more features).
        overlap: sequential matching: each image is matched with this many following images.
        quadratic_overlap: also match images at quadratically growing index distances.
        min_features: median SIFT features per image below which the images are rejected as too
            little textured to register.
        min_registered_fraction: fewer registered images than this fraction is an error;
            between it and 1 the reconstruction continues and the report states the fraction.
        ransac_max_error_m: inlier threshold of the robust Sim3 on camera centres [m]; a few
            times the estimated positions' noise (the observer's, measured in
            ``docs/reconstruction.md``).
        min_inlier_fraction: the Sim3 must explain at least this fraction of the registered
            images' centres within ``ransac_max_error_m``.
        seed: RANSAC and mapper seed.
        log_level: pycolmap's least logged severity (0 info, 1 warning, 2 error).
    """

    mode: SfmMode = "mapping"
    first_octave: int = 0
    max_features: int = 4096
    peak_threshold: float = 0.0066
    overlap: int = 10
    quadratic_overlap: bool = False
    min_features: int = 50
    min_registered_fraction: float = 0.5
    ransac_max_error_m: float = 0.4
    min_inlier_fraction: float = 0.5
    seed: int = 0
    log_level: int = 2

    def __post_init__(self) -> None:
        require(self.log_level in (0, 1, 2, 3), "sfm.log_level", "must be 0, 1, 2 or 3")
        require(self.mode in SFM_MODES, "sfm.mode", f"must be one of {SFM_MODES}, got "
                                                    f"{self.mode!r}")
        require(self.first_octave in (-1, 0, 1), "sfm.first_octave", "must be -1, 0 or 1")
        require(self.max_features >= 100, "sfm.max_features", "must be at least 100")
        require(0 < self.peak_threshold < 1, "sfm.peak_threshold", "must lie in (0, 1)")
        require(self.overlap >= 1, "sfm.overlap", "must be at least 1")
        require(self.min_features >= 8, "sfm.min_features", "must be at least 8")
        require(0 < self.min_registered_fraction <= 1, "sfm.min_registered_fraction",
                "must lie in (0, 1]")
        require(self.ransac_max_error_m > 0, "sfm.ransac_max_error_m", "must be positive [m]")
        require(0 < self.min_inlier_fraction <= 1, "sfm.min_inlier_fraction",
                "must lie in (0, 1]")


@dataclass(frozen=True)
class StereoConfig:
    """Dense depth by semi-global matching (OpenCV StereoSGBM) on rectified pairs of frames.

    Attributes:
        baseline_m: (min, target, max) distance between the two cameras of a pair [m]; each
            registered image is paired with the registered image within ``search_window``
            whose baseline is closest to the target, inside [min, max].
        search_window: partners are searched among this many images before and after.
        max_axis_angle_deg: most angle between the two optical axes of a pair [deg].
        partners: stereo pairs per reference image, alternately an earlier and a later image
            (each fills the strip the other leaves unmatched).
        min_depth_m: closest depth the disparity range covers [m].
        block_size: SGBM's matching block size [px] (odd).
        uniqueness_ratio: SGBM's uniqueness margin [%].
        speckle_window: SGBM's speckle filter window [px] (0 disables it).
    """

    baseline_m: tuple[float, float, float] = (0.2, 0.45, 0.8)
    search_window: int = 25
    max_axis_angle_deg: float = 20.0
    partners: int = 2
    min_depth_m: float = 0.5
    block_size: int = 5
    uniqueness_ratio: int = 10
    speckle_window: int = 100

    def __post_init__(self) -> None:
        lo, mid, hi = self.baseline_m
        require(0 < lo <= mid <= hi, "stereo.baseline_m",
                f"must be (min, target, max) with 0 < min <= target <= max, got {self.baseline_m}")
        require(self.search_window >= 1, "stereo.search_window", "must be at least 1")
        require(0 < self.max_axis_angle_deg < 90, "stereo.max_axis_angle_deg",
                "must lie in (0, 90) degrees")
        require(self.partners >= 1, "stereo.partners", "must be at least 1")
        require(self.min_depth_m > 0, "stereo.min_depth_m", "must be positive [m]")
        require(self.block_size >= 1 and self.block_size % 2 == 1, "stereo.block_size",
                "must be a positive odd number of pixels")
        require(0 <= self.uniqueness_ratio <= 100, "stereo.uniqueness_ratio", "must be in 0..100")
        require(self.speckle_window >= 0, "stereo.speckle_window", "must be >= 0")


@dataclass(frozen=True)
class FusionConfig:
    """TSDF fusion (Open3D VoxelBlockGrid), marching cubes, clean-up and decimation.

    Attributes:
        voxel_m: TSDF voxel size [m].
        trunc_voxels: truncation distance in voxels.
        max_depth_m: depths beyond this are not fused [m] (far, oblique, noisy).
        min_weight: voxels observed by fewer depth maps than this are not meshed.
        min_component_m2: connected components with less area than this are dropped [m^2].
        target_triangles: triangles after quadric decimation (the renderer's cost grows with
            them; the detail is kept in the texture). The render rate and view errors of
            several counts are measured in ``docs/reconstruction.md``.
        min_coverage: a mesh covering less than this fraction of the flight footprint is an
            error, raised before any mesh is written.
    """

    voxel_m: float = 0.04
    trunc_voxels: float = 4.0
    max_depth_m: float = 7.0
    min_weight: float = 2.0
    min_component_m2: float = 0.25
    target_triangles: int = 300
    min_coverage: float = 0.05

    def __post_init__(self) -> None:
        require(0.005 <= self.voxel_m <= 0.5, "fusion.voxel_m", "must lie in [0.005, 0.5] m")
        require(self.trunc_voxels >= 1, "fusion.trunc_voxels", "must be at least 1 voxel")
        require(self.max_depth_m > 0, "fusion.max_depth_m", "must be positive [m]")
        require(self.min_weight > 0, "fusion.min_weight", "must be positive")
        require(self.min_component_m2 >= 0, "fusion.min_component_m2", "must be >= 0 [m^2]")
        require(self.target_triangles >= 12, "fusion.target_triangles", "must be at least 12")
        require(0 <= self.min_coverage <= 1, "fusion.min_coverage", "must lie in [0, 1]")


@dataclass(frozen=True)
class TextureConfig:
    """Texture atlas (xatlas) and projective baking of the images into it.

    Attributes:
        size: side of the square texture [texels]; chosen so that a texel is about the
            images' own ground resolution (measured in ``docs/reconstruction.md``).
        gutter: padding between the atlas charts [texels]; texels next to a chart are filled with
            its border's values for mipmapping.
        weight_power: each image's contribution to a texel is weighted by
            (cos(angle) / distance)^weight_power, favouring close, head-on views.
        depth_tolerance: a texel is visible in an image when its depth is within this fraction
            (plus one voxel) of the mesh's depth at its pixel.
        hole_value: grey level of texels no image saw (255: white, like empty space).
    """

    size: int = 1024
    gutter: float = 4.0
    weight_power: float = 4.0
    depth_tolerance: float = 0.03
    hole_value: int = 255

    def __post_init__(self) -> None:
        require(64 <= self.size <= 8192, "texture.size", "must lie in [64, 8192] texels")
        require(self.gutter >= 0, "texture.gutter", "must be >= 0")
        require(self.weight_power >= 0, "texture.weight_power", "must be >= 0")
        require(0 < self.depth_tolerance < 1, "texture.depth_tolerance", "must lie in (0, 1)")
        require(0 <= self.hole_value <= 255, "texture.hole_value", "must be a grey level 0..255")


@dataclass(frozen=True)
class FallbackConfig:
    """What a reconstruction does when incremental mapping cannot register the images
    (:mod:`tubeaug.reconstruction.fallback`): it keeps the ESTIMATED poses, triangulates points
    and fuses stereo depth where features exist, and where that surface covers too little of
    the flight footprint builds geometric priors (a floor plane and four walls) textured by
    projecting the images onto them.

    The floor's height is not observable from the poses alone: it is measured from the sparse
    points below the cameras when enough of them lie on one horizontal plane, and otherwise
    ASSUMED at ``floor_z_m`` of the estimator's world frame (z up; the frame of the project's
    worlds and of a vehicle whose estimator starts on the floor has the floor at z = 0).
    Walls are vertical planes aligned with the world frame's axes: on each side, at the sparse
    points beyond the flight there when enough exist, otherwise ``wall_margin_m`` outside the
    estimated camera centres' bounds (an assumption the report's accuracy measures).

    Attributes:
        enabled: fall back at all (False: a registration failure is an error, as before).
        min_features: the triangulation's median SIFT features per image below which no
            triangulation is attempted (then priors only).
        min_surface_coverage: a triangulated stereo surface covering less of the flight
            footprint than this is replaced by the priors.
        floor_z_m: the assumed floor height [m, world frame] when the points do not give it.
        min_floor_points: sparse points on one plane below the cameras needed to measure the
            floor's height.
        floor_band_m: half-thickness of that plane [m].
        floor_clearance_m: floor points lie at least this far below the lowest camera [m].
        wall_margin_m: an unmeasured wall's distance outside the camera centres' bounds [m].
        min_wall_points: sparse points beyond the flight on one side needed to place its wall.
        wall_band_m: half-thickness of a wall's plane of points [m].
        min_plane_fraction: a plane is measured only when its band holds at least this
            fraction of the candidate points (wrong matches of a repetitive pattern scatter).
        wall_height_m: height of the prior walls above the floor [m].
        cell_m: the prior surfaces are split into cells of at most this size [m].
        min_contrast: median over the images of their 1st-99th percentile grey-level spread
            below which nothing can be made of them (one error, no mesh).
        texture_weight_power: the texture's ``weight_power`` on this path. At the estimated
            poses (not refined by structure from motion: 13 cm median error in the pitch) the
            images of one texel disagree by the pose error, so a mean of many of them ghosts
            every line and blurs every edge (``texture.weight_power`` 4 mixes many views);
            a high power lets the closest head-on view take each texel (seams where the
            choice changes instead of ghosts). Measured in the pitch: the main job's
            policy flew 35 % of the noise+wind validation episodes on the mean, 100 % on the
            sharp texture (docs/results/texture-poor/).
    """

    enabled: bool = True
    min_features: int = 8
    min_surface_coverage: float = 0.5
    floor_z_m: float = 0.0
    min_floor_points: int = 20
    floor_band_m: float = 0.1
    floor_clearance_m: float = 0.3
    wall_margin_m: float = 2.0
    min_wall_points: int = 20
    wall_band_m: float = 0.15
    min_plane_fraction: float = 0.5
    wall_height_m: float = 3.0
    cell_m: float = 1.5
    min_contrast: float = 4.0
    texture_weight_power: float = 32.0

    def __post_init__(self) -> None:
        require(self.min_features >= 1, "fallback.min_features", "must be at least 1")
        require(bool(math.isfinite(self.texture_weight_power)) and self.texture_weight_power >= 0,
                "fallback.texture_weight_power", "must be a finite number >= 0")
        require(0 <= self.min_surface_coverage <= 1, "fallback.min_surface_coverage",
                "must lie in [0, 1]")
        require(bool(math.isfinite(self.floor_z_m)), "fallback.floor_z_m", "must be finite [m]")
        require(self.min_floor_points >= 3, "fallback.min_floor_points", "must be at least 3")
        require(self.floor_band_m > 0, "fallback.floor_band_m", "must be positive [m]")
        require(self.floor_clearance_m >= 0, "fallback.floor_clearance_m", "must be >= 0 [m]")
        require(self.wall_margin_m > 0, "fallback.wall_margin_m", "must be positive [m]")
        require(self.min_wall_points >= 3, "fallback.min_wall_points", "must be at least 3")
        require(self.wall_band_m > 0, "fallback.wall_band_m", "must be positive [m]")
        require(0 < self.min_plane_fraction <= 1, "fallback.min_plane_fraction",
                "must lie in (0, 1]")
        require(self.wall_height_m > 0, "fallback.wall_height_m", "must be positive [m]")
        require(0.1 <= self.cell_m <= 20, "fallback.cell_m", "must lie in [0.1, 20] m")
        require(self.min_contrast >= 0, "fallback.min_contrast", "must be >= 0 grey levels")


@dataclass(frozen=True)
class ReconstructionConfig:
    """All stages of :func:`tubeaug.reconstruction.reconstruct`.

    Attributes:
        min_images: fewer images than this is an error (structure from motion needs overlap).
        num_threads: threads of pycolmap, OpenCV and Open3D (1: one core per process).
        coverage_grid_m: spacing of the floor grid on which coverage is sampled [m].
        coverage_tolerance_m: a grid point is covered when the mesh is hit within this distance
            of the floor [m].
        progress: log a line per stage (and per block of images) with times.
        fallback: what happens when incremental mapping cannot register the images.
    """

    sfm: SfmConfig = field(default_factory=SfmConfig)
    stereo: StereoConfig = field(default_factory=StereoConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    texture: TextureConfig = field(default_factory=TextureConfig)
    fallback: FallbackConfig = field(default_factory=FallbackConfig)
    min_images: int = 10
    num_threads: int = 1
    coverage_grid_m: float = 0.05
    coverage_tolerance_m: float = 0.1
    progress: bool = True

    def __post_init__(self) -> None:
        require(self.min_images >= 3, "min_images", "must be at least 3")
        require(1 <= self.num_threads <= 256, "num_threads", "must lie in 1..256")
        require(0 < self.coverage_grid_m <= 1, "coverage_grid_m", "must lie in (0, 1] m")
        require(self.coverage_tolerance_m > 0, "coverage_tolerance_m", "must be positive [m]")

    def digest(self, *parts: str) -> str:
        """A digest of the named sub-configs (all when none is named), for resuming stages."""
        d = dataclasses.asdict(self)
        keys = parts or tuple(sorted(d))
        blob = json.dumps({k: d[k] for k in keys}, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Imaging:
    """How the demonstration's images are taken for the reconstruction.

    Attributes:
        every: one image every this many control steps.
        width, height: reconstruction image size [px].
        fov_deg: horizontal field of view [deg] (wider than the policy's, see
            :mod:`tubeaug.experiments.demo_flight`); None: the one whose vertical field of view
            equals the policy camera's horizontal one.
        tube_samples: tube-sample views in the report.
        tube_half_widths: (8,) tube half-widths for the tube-sample views; None: the expert's
            tube (its design's box Z).
    """

    every: int = 2
    width: int = 320
    height: int = 240
    fov_deg: float | None = 130.0
    tube_samples: int = 600
    tube_half_widths: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        require(self.every >= 1, "imaging.every", "must be at least 1")
        require(self.width >= 16 and self.height >= 16, "imaging.width",
                "width and height must be at least 16 px")
        require(self.fov_deg is None or 0 < self.fov_deg < 180, "imaging.fov_deg",
                "must lie in (0, 180) degrees or be None")
        require(self.tube_half_widths is None or len(self.tube_half_widths) == 8,
                "imaging.tube_half_widths", "must have 8 values or be None")
        require(self.tube_samples >= 1, "imaging.tube_samples", "must be at least 1")


@dataclass(frozen=True)
class ReconstructionSetup:
    """How a job reconstructs its augmentation world from its own demonstration.

    Attributes:
        imaging: the reconstruction camera and the report's tube views.
        settings: the stages' settings.
    """

    imaging: Imaging = field(default_factory=Imaging)
    settings: ReconstructionConfig = field(default_factory=ReconstructionConfig)
