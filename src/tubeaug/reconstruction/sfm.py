"""Sparse structure from motion with pycolmap on the CPU, aligned to the estimated poses.

SIFT features, sequential matching and incremental mapping recover the camera poses up to a
similarity; a robust Sim3 (LO-RANSAC, :func:`pycolmap.estimate_sim3d_robust`) fitted from the
reconstructed camera centres to the ESTIMATED ones (observer position) then fixes scale, frame and
gravity direction. The estimated poses' noise (centimetres) averages out over the images, while the
relative geometry stays that of the bundle adjustment. Alternatively (``mode="triangulation"``)
the estimated poses are held fixed and only the points are triangulated.

pycolmap's pixel convention puts the centre of the top-left pixel at (0.5, 0.5), OpenCV's at
(0, 0): the principal point is shifted by half a pixel on the way in; poses are unaffected.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from tubeaug.errors import ConfigError
from tubeaug.reconstruction.config import SfmConfig
from tubeaug.reconstruction.records import FlightImages
from tubeaug.reconstruction.summaries import SfmSummary, Sim3Fit
from tubeaug.vision.camera.pinhole import invert_rigid

if TYPE_CHECKING:
    import pycolmap


class _Sim3dEstimate(TypedDict):
    """What :func:`pycolmap.estimate_sim3d_robust` returns when it finds a similarity.

    Attributes:
        tgt_from_src: the similarity from the source to the target points.
        num_inliers: points within the RANSAC threshold.
        inlier_mask: (M,) bool, which points are inliers.
    """

    tgt_from_src: pycolmap.Sim3d
    num_inliers: int
    inlier_mask: np.ndarray


class RegistrationError(ConfigError):
    """Structure from motion could not register the images (too few features, no model, too
    few images registered): a :class:`~tubeaug.errors.ConfigError` after which the pipeline may
    fall back to the estimated poses (:mod:`tubeaug.reconstruction.fallback`).

    Attributes:
        features_median: the images' median SIFT features, when they were counted.
    """

    def __init__(self, field: str, reason: str, features_median: float | None = None) -> None:
        super().__init__(field, reason)
        self.features_median = features_median


@dataclass(frozen=True, eq=False)
class SparseModel:
    """Registered camera poses and sparse points in the world frame.

    Attributes:
        poses: (N, 4, 4) camera-to-world T_IC of every input image after alignment; NaN where
            the image was not registered.
        registered: (N,) bool, the image has a pose.
        points: (P, 3) triangulated points [m, world frame].
        info: counts, reprojection error [px], Sim3 scale and inliers.
    """

    poses: np.ndarray
    registered: np.ndarray
    points: np.ndarray
    info: SfmSummary


def image_names(n: int) -> list[str]:
    """File names of the n images in the COLMAP folder, in input order."""
    return [f"{i:05d}.png" for i in range(n)]


def _write_images(images: np.ndarray, folder: Path) -> list[str]:
    from PIL import Image

    folder.mkdir(parents=True, exist_ok=True)
    names = image_names(len(images))
    for name, im in zip(names, images, strict=True):
        Image.fromarray(im).save(folder / name, compress_level=1)
    return names


def _pinhole_params(k: np.ndarray) -> str:
    """COLMAP PINHOLE parameters fx, fy, cx, cy from an OpenCV K (half-pixel shift)."""
    return ",".join(repr(float(v)) for v in (k[0, 0], k[1, 1], k[0, 2] + 0.5, k[1, 2] + 0.5))


def extract_and_match(flight: FlightImages, cfg: SfmConfig, work: Path, threads: int
                      ) -> tuple[Path, list[str], float]:
    """Write the images, extract SIFT, match sequentially; returns (database, names, median
    features per image).

    Raises:
        ConfigError: when the images have too little texture for features.
    """
    import pycolmap

    names = _write_images(flight.images, work / "images")
    db = work / "database.db"
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = "PINHOLE"
    reader.camera_params = _pinhole_params(flight.intrinsics)
    ext = pycolmap.FeatureExtractionOptions()
    ext.num_threads = threads
    ext.use_gpu = False
    ext.max_image_size = max(flight.size) * 2
    ext.sift.first_octave = cfg.first_octave
    ext.sift.max_num_features = cfg.max_features
    ext.sift.peak_threshold = cfg.peak_threshold
    pycolmap.extract_features(db, work / "images", names, camera_mode=pycolmap.CameraMode.SINGLE,
                              reader_options=reader, extraction_options=ext,
                              device=pycolmap.Device.cpu)
    database = pycolmap.Database.open(db)
    try:
        ids = {im.name: im.image_id for im in database.read_all_images()}
        counts = np.array([database.num_keypoints_for_image(ids[n]) if n in ids else 0
                           for n in names])
    finally:
        database.close()
    median = float(np.median(counts))
    if median < cfg.min_features:
        raise RegistrationError("images", f"too little texture to register: a median of "
                                          f"{median:.0f} SIFT features per image "
                                          f"(sfm.min_features = {cfg.min_features}); the images "
                                          "must show textured surfaces (a constant or blurred "
                                          "scene cannot be matched)", median)
    match = pycolmap.FeatureMatchingOptions()
    match.num_threads = threads
    match.use_gpu = False
    pairing = pycolmap.SequentialPairingOptions()
    pairing.overlap = cfg.overlap
    pairing.quadratic_overlap = cfg.quadratic_overlap
    pairing.num_threads = threads
    pycolmap.match_sequential(db, matching_options=match, pairing_options=pairing,
                              device=pycolmap.Device.cpu)
    return db, names, median


def _mapper_options(cfg: SfmConfig, threads: int) -> pycolmap.IncrementalPipelineOptions:
    import pycolmap

    opt = pycolmap.IncrementalPipelineOptions()
    opt.num_threads = threads
    opt.random_seed = cfg.seed
    opt.multiple_models = False
    opt.extract_colors = False
    opt.ba_refine_focal_length = False
    opt.ba_refine_principal_point = False
    opt.ba_refine_extra_params = False
    opt.mapper.abs_pose_refine_focal_length = False
    opt.mapper.abs_pose_refine_extra_params = False
    return opt


def _incremental(db: Path, work: Path, cfg: SfmConfig, threads: int) -> pycolmap.Reconstruction:
    import pycolmap

    out = work / "sparse"
    out.mkdir(parents=True, exist_ok=True)
    models = pycolmap.incremental_mapping(db, work / "images", out, _mapper_options(cfg, threads))
    if not models:
        raise RegistrationError("images", "structure from motion registered no images: no "
                                          "image pair had enough verified feature matches (too "
                                          "little texture or overlap between neighbouring "
                                          "images)")
    return max(models.values(), key=lambda r: r.num_reg_images())


def _triangulate(flight: FlightImages, db: Path, work: Path, cfg: SfmConfig,
                 threads: int) -> pycolmap.Reconstruction:
    """A reconstruction at the estimated poses, with points triangulated from the matches."""
    import pycolmap

    database = pycolmap.Database.open(db)
    try:
        cameras = database.read_all_cameras()
        images = database.read_all_images()
        keypoints = {im.image_id: database.read_keypoints(im.image_id) for im in images}
    finally:
        database.close()
    rec = pycolmap.Reconstruction()
    for cam in cameras:
        rec.add_camera_with_trivial_rig(cam)
    t_ci = invert_rigid(flight.poses_estimated)
    for im in images:
        i = int(Path(im.name).stem)
        image = pycolmap.Image(name=im.name, keypoints=keypoints[im.image_id][:, :2]
                               .astype(np.float64), camera_id=im.camera_id,
                               image_id=im.image_id)
        rec.add_image_with_trivial_frame(image, pycolmap.Rigid3d(t_ci[i, :3, :4]))
    out = work / "sparse" / "0"
    out.mkdir(parents=True, exist_ok=True)
    return pycolmap.triangulate_points(rec, db, work / "images", out, clear_points=True,
                                       options=_mapper_options(cfg, threads))


def _centres(rec: pycolmap.Reconstruction, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Registered image indices (R,) and their camera centres (R, 3) in the model's frame."""
    idx, centres = [], []
    for im in rec.images.values():
        if im.has_pose:
            idx.append(int(Path(im.name).stem))
            centres.append(np.asarray(im.projection_center(), dtype=float))
    order = np.argsort(idx)
    return np.asarray(idx, int)[order], np.asarray(centres, float).reshape(-1, 3)[order]


def align_to_estimates(rec: pycolmap.Reconstruction, flight: FlightImages, cfg: SfmConfig
                       ) -> Sim3Fit:
    """Fit and apply the Sim3 from the model's camera centres to the estimated ones.

    Raises:
        ConfigError: when no similarity explains enough of the estimated centres.
    """
    import pycolmap

    idx, src = _centres(rec, len(flight))
    tgt = flight.poses_estimated[idx, :3, 3]
    ransac = pycolmap.RANSACOptions()
    ransac.max_error = cfg.ransac_max_error_m
    ransac.random_seed = cfg.seed
    ransac.num_threads = 1
    spread = float(np.linalg.norm(tgt - tgt.mean(0), axis=1).max()) if len(tgt) else 0.0
    if len(idx) < 3 or spread < 2 * cfg.ransac_max_error_m:
        raise ConfigError("poses_estimated", f"cannot align the reconstruction: {len(idx)} "
                                             f"registered cameras spread over {spread:.2f} m; a "
                                             "similarity needs at least 3 cameras spread well "
                                             "beyond the estimates' noise "
                                             f"(sfm.ransac_max_error_m = {cfg.ransac_max_error_m})")
    # the stub declares Sim3d | None; the binding returns a dict of the estimate, or None
    est: _Sim3dEstimate | None = pycolmap.estimate_sim3d_robust(  # type: ignore[assignment]
        src, tgt, ransac)
    inliers = int(est["num_inliers"]) if est else 0
    if not est or inliers < cfg.min_inlier_fraction * len(idx):
        raise ConfigError("poses_estimated", f"the Sim3 alignment to the estimated camera "
                                             f"centres failed: {inliers} of {len(idx)} within "
                                             f"{cfg.ransac_max_error_m} m (need "
                                             f"{cfg.min_inlier_fraction:.0%}); the estimated "
                                             "poses do not match the images' motion")
    sim = est["tgt_from_src"]
    rec.transform(sim)
    _, aligned = _centres(rec, len(flight))
    resid = np.linalg.norm(aligned - tgt, axis=1)
    return Sim3Fit(float(sim.scale), inliers, float(np.median(resid)), float(resid.max()))


def sparse_model(rec: pycolmap.Reconstruction, n: int, info: SfmSummary) -> SparseModel:
    """Poses (NaN where unregistered) and points of an aligned reconstruction."""
    poses = np.full((n, 4, 4), np.nan)
    for im in rec.images.values():
        if im.has_pose:
            cw = np.eye(4)
            cw[:3, :4] = np.asarray(im.cam_from_world().matrix(), dtype=float)
            poses[int(Path(im.name).stem)] = invert_rigid(cw)
    pts = np.array([p.xyz for p in rec.points3D.values()], dtype=float).reshape(-1, 3)
    registered = np.all(np.isfinite(poses), axis=(1, 2))
    return SparseModel(poses, registered, pts, info)


def run_sfm(flight: FlightImages, cfg: SfmConfig, work: Path, threads: int = 1) -> SparseModel:
    """Structure from motion on ``flight`` in the folder ``work``; poses in the world frame.

    Raises:
        ConfigError: too little texture, nothing or too little registered, failed alignment.
    """
    import pycolmap

    pycolmap.logging.minloglevel = cfg.log_level
    db, _, median_features = extract_and_match(flight, cfg, work, threads)
    if cfg.mode == "mapping":
        rec = _incremental(db, work, cfg, threads)
    else:
        rec = _triangulate(flight, db, work, cfg, threads)
    n_reg = int(rec.num_reg_images())
    frac = n_reg / len(flight)
    if frac < cfg.min_registered_fraction:
        raise RegistrationError("images", f"only {n_reg} of {len(flight)} images registered "
                                          f"({frac:.0%} < sfm.min_registered_fraction = "
                                          f"{cfg.min_registered_fraction:.0%}): too little "
                                          "texture or overlap between neighbouring images",
                                          median_features)
    info = SfmSummary(cfg.mode, median_features, n_reg, frac, int(rec.num_points3D()),
                      float(rec.compute_mean_reprojection_error()))
    if cfg.mode == "mapping":
        fit = align_to_estimates(rec, flight, cfg)
        info = dataclasses.replace(info, sim3_scale=fit.scale, sim3_inliers=fit.inliers,
                                   sim3_residual_median_m=fit.residual_median_m,
                                   sim3_residual_max_m=fit.residual_max_m)
    rec.write(work / "sparse" / "0")
    return sparse_model(rec, len(flight), info)
