"""Reconstruction on a small synthetic flight with known truth, resuming, and bad inputs."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.io import to_jsonable
from tubeaug.reconstruction.config import ReconstructionConfig, TextureConfig
from tubeaug.reconstruction.pipeline import reconstruct
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.report import ReconstructionReport
from tubeaug.reconstruction.summaries import StagesResumed
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import load_mesh_world
from tubeaug.vision.worlds.world import WorldConfig

N_IMAGES = 30
NOISE_M = 0.03
CAMERA = CameraConfig(fov_deg=115.6, width=160, height=120)
SMALL = ReconstructionConfig(texture=TextureConfig(size=512), progress=False)


def path_states(n: int) -> np.ndarray:
    """n states along a small figure-eight (x +-2 m, y +-1 m) at 1.5 m, level, slow."""
    s = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = np.zeros((n, 8))
    x[:, 0], x[:, 1], x[:, 2] = 2.0 * np.sin(s), 1.0 * np.sin(2 * s), 1.5
    return x


def small_flight(seed: int = 0) -> FlightImages:
    """30 images 160 x 120 of the default room; estimated centres with 3 cm noise per axis."""
    x = path_states(N_IMAGES)
    with Renderer(WorldConfig(), CAMERA) as r:
        images = r.render_states(x)
    est = x.copy()
    est[:, :3] += np.random.default_rng(seed).normal(0, NOISE_M, (N_IMAGES, 3))
    return FlightImages(images, CAMERA.intrinsics, camera_poses(est, CAMERA),
                        camera_poses(x, CAMERA), np.arange(N_IMAGES) * 0.2)


def small_evaluation(offset: float = 0.0) -> EvaluationInputs:
    ref = path_states(60)
    ref[:, 0] += offset
    return EvaluationInputs(reference=ref, tube_half_widths=np.array([0.3, 0.3, 0.2, 0, 0, 0,
                                                                      0.1, 0.1]),
                            true_world=build_world(WorldConfig()), tube_samples=60)


@pytest.fixture(scope="module")
def flight() -> FlightImages:
    return small_flight()


@pytest.fixture(scope="module")
def done(flight: FlightImages, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("recon") / "out"
    return out, reconstruct(flight, SMALL, out, small_evaluation())


def test_small_flight_registers_aligns_and_covers(done: tuple[Path, object]) -> None:
    out, rep = done
    assert rep.registered_fraction >= 0.9
    # the Sim3 averages the estimates' 3 cm noise over 30 centres
    assert rep.camera_centre_error_median_m < 0.03
    assert rep.camera_centre_error_max_m < 0.08
    # 30 sparse images see the footprint's rim in few stereo pairs (measured: 0.92)
    assert rep.coverage >= 0.85
    assert rep.accuracy_median_m < 0.03
    assert rep.completeness > 0.7
    assert 12 <= rep.triangles <= SMALL.fusion.target_triangles
    # along the reference the reconstruction looks like the room
    assert rep.reference_views is not None and rep.tube_views is not None
    assert rep.reference_views.mae_grey_nonwhite < 12
    assert rep.reference_views.white_fraction < 0.1
    assert rep.tube_views.views == 60 and rep.reference_views.views == 60
    assert rep.sfm.sim3_scale is not None and rep.sfm.registered == rep.registered
    assert rep.surface.triangles == rep.triangles
    assert all(s > 0 for s in dataclasses.asdict(rep.stage_seconds).values())
    saved = json.loads((out / "report.json").read_text())
    assert saved["coverage"] == pytest.approx(rep.coverage)
    assert saved["tube_views"]["white_fraction"] == rep.tube_views.white_fraction
    assert (out / "report.md").read_text().startswith("# Reconstruction report")
    assert (out / "contact_sheet.png").is_file()
    assert rep.files.contact_sheet == "contact_sheet.png"


def test_written_report_reads_back_as_the_same_typed_record(done: tuple[Path, object]) -> None:
    out, rep = done
    assert ReconstructionReport.read(out) == rep
    assert ReconstructionReport.read(out / "report.json") == rep
    saved = json.loads((out / "stages" / "sfm.json").read_text())
    assert saved["info"] == to_jsonable(rep.sfm) and saved["name"] == "sfm"


def test_report_of_another_schema_is_refused_naming_the_field(done: tuple[Path, object],
                                                               tmp_path: Path) -> None:
    data = json.loads((done[0] / "report.json").read_text())
    data["sfm"]["sim3_scael"] = 1.0
    (tmp_path / "report.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=r"sfm\.sim3_scael"):
        ReconstructionReport.read(tmp_path)


def test_written_mesh_loads_as_a_textured_world(done: tuple[Path, object]) -> None:
    _, rep = done
    world = load_mesh_world(WorldConfig(source=rep.mesh))
    assert world.n_triangles == rep.triangles
    assert len(world.textures) == 1 and world.textures[0].shape == (512, 512)
    assert int(world.layer.min()) == 0  # every vertex textured
    lo, hi = world.bounds
    assert lo[2] > -0.3 and hi[2] < 3.6  # inside the room's height (floor 0, ceiling 3.5)


def test_rerun_resumes_finished_stages(flight: FlightImages, done: tuple[Path, object],
                                      tmp_path: Path) -> None:
    out = tmp_path / "out"
    shutil.copytree(done[0], out)
    records = {p.name: p.stat().st_mtime_ns for p in (out / "stages").glob("*.json")}
    again = reconstruct(flight, SMALL, out, small_evaluation())
    assert again.resumed == StagesResumed(sfm=True, stereo=True, surface=True, texture=True)
    for name in ("sfm", "stereo", "surface", "texture"):
        assert (out / "stages" / f"{name}.json").stat().st_mtime_ns == records[f"{name}.json"]
    # resumed stages give the same summaries, timings and mesh as the run that made them
    first = done[1]
    assert isinstance(first, ReconstructionReport)
    assert (again.sfm, again.stereo, again.surface) == (first.sfm, first.stereo, first.surface)
    assert again.stage_seconds.sfm == first.stage_seconds.sfm
    assert again.triangles == first.triangles and again.coverage == first.coverage
    # a changed texture setting redoes the texture only
    cfg = dataclasses.replace(SMALL, texture=TextureConfig(size=256))
    third = reconstruct(flight, cfg, out, small_evaluation())
    assert third.resumed == StagesResumed(sfm=True, stereo=True, surface=True, texture=False)
    assert third.texture_size == 256
    # a stage record whose summary does not fit this version's type is redone, not trusted
    record = out / "stages" / "surface.json"
    data = json.loads(record.read_text())
    data["info"]["unknown_count"] = 1
    record.write_text(json.dumps(data))
    fourth = reconstruct(flight, cfg, out, small_evaluation())
    assert fourth.resumed == StagesResumed(sfm=True, stereo=True, surface=False, texture=True)
    assert fourth.surface == first.surface


def test_mesh_covering_nothing_of_the_flight_area_is_an_error(
        flight: FlightImages, done: tuple[Path, object], tmp_path: Path) -> None:
    out, _ = done
    copy = tmp_path / "out"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("mesh", "texture.json"))
    with pytest.raises(ConfigError, match="covers 0.0% of the reference footprint"):
        reconstruct(flight, SMALL, copy, small_evaluation(offset=40.0))
    assert not (copy / "mesh").exists()


def test_too_few_images_is_an_error(flight: FlightImages, tmp_path: Path) -> None:
    few = FlightImages(flight.images[:5], flight.intrinsics, flight.poses_estimated[:5])
    with pytest.raises(ConfigError, match="5 images are too few"):
        reconstruct(few, SMALL, tmp_path)


def test_textureless_images_are_an_error(flight: FlightImages, tmp_path: Path) -> None:
    grey = FlightImages(np.full_like(flight.images, 128), flight.intrinsics,
                        flight.poses_estimated)
    with pytest.raises(ConfigError, match="too little texture"):
        reconstruct(grey, SMALL, tmp_path)
    assert not (tmp_path / "sparse.npz").exists()


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_missing_or_non_finite_poses_are_an_error(flight: FlightImages, bad: float) -> None:
    poses = flight.poses_estimated.copy()
    poses[7, 0, 3] = bad
    with pytest.raises(ConfigError, match="image 7"):
        FlightImages(flight.images, flight.intrinsics, poses)


def test_pose_count_must_match_images(flight: FlightImages) -> None:
    with pytest.raises(ConfigError, match="poses_estimated"):
        FlightImages(flight.images, flight.intrinsics, flight.poses_estimated[:-1])


def test_inconsistent_estimated_poses_fail_the_alignment(flight: FlightImages,
                                                         tmp_path: Path) -> None:
    shuffled = flight.poses_estimated[np.random.default_rng(1).permutation(N_IMAGES)]
    bad = FlightImages(flight.images, flight.intrinsics, shuffled)
    with pytest.raises(ConfigError, match="Sim3 alignment"):
        reconstruct(bad, SMALL, tmp_path)


def test_triangulation_mode_keeps_the_estimated_poses(flight: FlightImages,
                                                      tmp_path: Path) -> None:
    from tubeaug.reconstruction.config import SfmConfig
    from tubeaug.reconstruction.sfm import run_sfm

    model = run_sfm(flight, SfmConfig(mode="triangulation"), tmp_path)
    assert model.registered.all()
    np.testing.assert_allclose(model.poses, flight.poses_estimated, atol=1e-6)
    assert model.info.points > 50
    assert model.info.sim3_scale is None  # no alignment: the poses are the estimates
    # the estimates' 3 cm noise shows up as reprojection error (pixels of ~2.5 cm at 1.5 m)
    assert 0.2 < model.info.reprojection_error_px < 4.0


def test_without_evaluation_inputs_coverage_uses_the_demonstration_footprint(
        flight: FlightImages, done: tuple[Path, object], tmp_path: Path) -> None:
    out, _ = done
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    rep = reconstruct(flight, SMALL, copy)
    assert rep.resumed == StagesResumed(sfm=True, stereo=True, surface=True, texture=True)
    assert rep.footprint_source == "demonstration"
    assert rep.coverage >= 0.7  # the demonstration camera's own (wider) footprint
    assert rep.accuracy_median_m is None and rep.tube_views is None
    assert rep.reference_views is None and rep.files.contact_sheet is None
    assert rep.camera_centre_error_median_m < 0.03  # true poses alone give the centre error


def test_the_same_flight_gives_a_byte_identical_mesh_and_texture(
        flight: FlightImages, done: tuple[Path, object], tmp_path: Path) -> None:
    """Reproducible chain: a second reconstruction from nothing writes the same OBJ, MTL and
    texture bytes (the texture atlas is deterministic), hence the same augmentation images."""
    again = tmp_path / "again"
    reconstruct(flight, SMALL, again, small_evaluation())
    files = sorted(p.relative_to(done[0] / "mesh") for p in (done[0] / "mesh").iterdir())
    assert files and files == sorted(p.relative_to(again / "mesh")
                                     for p in (again / "mesh").iterdir())
    for name in files:
        assert (again / "mesh" / name).read_bytes() == (done[0] / "mesh" / name).read_bytes(), name
