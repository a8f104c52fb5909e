"""The reconstruction's fallback when incremental mapping cannot register the images: the
estimated poses, triangulation where features exist, a floor plane and walls where they do not,
the path recorded with why; and the one error when nothing can be made of the images."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.reconstruction.config import (
    FallbackConfig,
    ReconstructionConfig,
    SfmConfig,
    TextureConfig,
)
from tubeaug.reconstruction.pipeline import read_path, reconstruct
from tubeaug.reconstruction.priors import floor_plane, prior_surfaces, wall_planes
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.summaries import StagesResumed
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import WorldConfig

N_IMAGES = 30
CAMERA = CameraConfig(fov_deg=115.6, width=160, height=120)
SMALL = ReconstructionConfig(texture=TextureConfig(size=512), progress=False)
CONCRETE = WorldConfig(style="concrete")


def path_states(n: int) -> np.ndarray:
    """n states along a small figure-eight (x +-2 m, y +-1 m) at 1.5 m, level."""
    s = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = np.zeros((n, 8))
    x[:, 0], x[:, 1], x[:, 2] = 2.0 * np.sin(s), 1.0 * np.sin(2 * s), 1.5
    return x


def flight_in(world: WorldConfig) -> FlightImages:
    """30 images 160 x 120 of ``world``; estimated centres with 3 cm noise per axis."""
    x = path_states(N_IMAGES)
    with Renderer(world, CAMERA) as r:
        images = r.render_states(x)
    est = x.copy()
    est[:, :3] += np.random.default_rng(0).normal(0, 0.03, (N_IMAGES, 3))
    return FlightImages(images, CAMERA.intrinsics, camera_poses(est, CAMERA),
                        camera_poses(x, CAMERA), np.arange(N_IMAGES) * 0.2)


def evaluation_in(world: WorldConfig) -> EvaluationInputs:
    return EvaluationInputs(reference=path_states(60),
                            tube_half_widths=np.array([0.3, 0.3, 0.2, 0, 0, 0, 0.1, 0.1]),
                            true_world=build_world(world), tube_samples=60)


CENTRES = np.stack([np.linspace(-2, 2, 40), np.linspace(-1, 1, 40), np.full(40, 1.5)], 1)


def test_floor_height_is_measured_from_sparse_points_on_one_plane() -> None:
    rng = np.random.default_rng(0)
    floor = np.column_stack([rng.uniform(-4, 4, (200, 2)), rng.normal(0.37, 0.01, 200)])
    stray = rng.uniform([-4, -4, -1.0], [4, 4, 1.0], (80, 3))  # wrong matches
    plane = floor_plane(np.concatenate([floor, stray]), CENTRES, FallbackConfig())
    assert plane.source == "sparse points" and plane.points >= 200
    assert plane.position_m == pytest.approx(0.37, abs=0.01)


def test_scattered_points_leave_the_floor_at_the_assumed_height() -> None:
    stray = np.random.default_rng(1).uniform([-4, -4, -2.0], [4, 4, 1.0], (300, 3))
    assert floor_plane(stray, CENTRES, FallbackConfig()).position_m == 0.0
    plane = floor_plane(np.zeros((0, 3)), CENTRES, FallbackConfig(floor_z_m=-0.2))
    assert (plane.position_m, plane.source, plane.points) == (-0.2, "assumed", 0)


def test_walls_lie_on_their_points_or_a_margin_outside_the_flight() -> None:
    rng = np.random.default_rng(2)
    wall = np.column_stack([rng.normal(5.5, 0.02, 100), rng.uniform(-3, 3, 100),
                            rng.uniform(0.5, 2.5, 100)])
    walls = {w.name: w for w in wall_planes(wall, CENTRES, 0.0, FallbackConfig())}
    assert walls["wall +x"].source == "sparse points"
    assert walls["wall +x"].position_m == pytest.approx(5.5, abs=0.02)
    assert walls["wall -x"].position_m == pytest.approx(-4.0)  # -2 m minus the 2 m margin
    assert walls["wall -y"].position_m == pytest.approx(-3.0)
    assert walls["wall +y"].position_m == pytest.approx(3.0)
    assert {w.source for n, w in walls.items() if n != "wall +x"} == {"assumed"}


def test_prior_mesh_is_a_floor_and_four_walls_in_cells() -> None:
    cfg = FallbackConfig()
    mesh, planes = prior_surfaces(np.zeros((0, 3)), CENTRES, cfg)
    assert [p.name for p in planes] == ["floor", "wall -x", "wall +x", "wall -y", "wall +y"]
    length, width = 8.0, 6.0  # the flight's 4 x 2 m and the 2 m margins
    assert mesh.area_m2 == pytest.approx(length * width + 2 * (length + width) * 3.0)
    edges = mesh.vertices[mesh.faces] - np.roll(mesh.vertices[mesh.faces], 1, axis=1)
    assert np.linalg.norm(edges, axis=2).max() <= cfg.cell_m * np.sqrt(2) + 1e-9
    assert mesh.vertices[:, 2].min() == 0.0 and mesh.vertices[:, 2].max() == 3.0


def test_a_floor_not_below_the_cameras_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"fallback\.floor_z_m.*not below the cameras"):
        prior_surfaces(np.zeros((0, 3)), CENTRES, FallbackConfig(floor_z_m=2.0))


@pytest.fixture(scope="module")
def concrete(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, FlightImages, object]:
    out = tmp_path_factory.mktemp("concrete") / "out"
    flight = flight_in(CONCRETE)
    return out, flight, reconstruct(flight, SMALL, out, evaluation_in(CONCRETE))


def test_plain_floor_falls_back_to_priors_and_records_why(concrete: tuple) -> None:
    out, flight, rep = concrete
    path = read_path(out)
    assert path is not None and path.path == "priors"
    assert path.reasons[0].startswith("mapping: too little texture to register")
    assert path.reasons[1].startswith("triangulation:")
    assert path.priors is not None and path.priors.planes[0].name == "floor"
    # the concrete room's floor is the world frame's z = 0, which the fallback assumes
    assert path.priors.planes[0].position_m == 0.0
    assert rep.coverage > 0.95  # the floor plane under the whole footprint
    assert rep.registered == len(flight) and rep.triangles == rep.surface.triangles
    assert rep.reference_views.white_fraction < 0.02
    assert rep.reference_views.mae_grey_nonwhite < 10  # a texture from the frames, not white
    md = (out / "report.md").read_text()
    assert "Reconstruction path: **priors**" in md and "| floor | 0.000 | assumed | 0 |" in md


def test_rerun_of_a_fallback_resumes_without_retrying_mapping(concrete: tuple,
                                                              tmp_path: Path) -> None:
    import shutil

    out, flight, rep = concrete
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    again = reconstruct(flight, SMALL, copy, evaluation_in(CONCRETE))
    assert again.resumed.surface and again.resumed.texture
    assert (copy / "mesh" / "reconstruction_1.png").read_bytes() == \
        (out / "mesh" / "reconstruction_1.png").read_bytes()
    assert read_path(copy) == read_path(out)
    assert again.sfm == rep.sfm  # the features counted by the mapping it did not retry


def test_without_the_fallback_a_plain_floor_is_the_registration_error(concrete: tuple,
                                                                      tmp_path: Path) -> None:
    _, flight, _ = concrete
    cfg = dataclasses.replace(SMALL, fallback=FallbackConfig(enabled=False))
    with pytest.raises(ConfigError, match="too little texture to register"):
        reconstruct(flight, cfg, tmp_path)


def test_images_of_nothing_are_one_clear_error(concrete: tuple, tmp_path: Path) -> None:
    _, flight, _ = concrete
    black = FlightImages(np.full_like(flight.images, 3), flight.intrinsics,
                         flight.poses_estimated)
    with pytest.raises(ConfigError, match="too little texture to reconstruct anything"):
        reconstruct(black, SMALL, tmp_path)
    assert not (tmp_path / "mesh").exists() and not (tmp_path / "sparse.npz").exists()


def test_a_high_weight_power_lets_the_closest_head_on_view_take_each_texel() -> None:
    """Two downward views of a 1 m square floor, centred over it: A at 1 m seeing grey 100,
    B at 2 m seeing grey 200. A texel at r from the centre weighs A over B by
    ((cos_A / d_A) / (cos_B / d_B))^p = ((4 + r^2) / (2 (1 + r^2)))^p, 1.5^p (corners) to 2^p
    (centre): the mean of power 4 lies at 105.9-116.5 grey levels (A's 5.1-16 times B's
    weight), the fallback's power 32 gives A's own 100 (B's weight < 3e-6 of A's)."""
    from tubeaug.reconstruction.fusion import SurfaceMesh
    from tubeaug.reconstruction.texture import bake, uv_atlas

    mesh = SurfaceMesh(np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]],
                                float), np.array([[0, 1, 2], [0, 2, 3]], np.int32))
    down = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])  # optical z along the world's -z
    poses = np.stack([np.eye(4), np.eye(4)])
    poses[:, :3, :3], poses[0, 2, 3], poses[1, 2, 3] = down, 1.0, 2.0
    cam = CameraConfig(fov_deg=120.0, width=96, height=96)
    images = np.stack([np.full((96, 96), 100, np.uint8), np.full((96, 96), 200, np.uint8)])
    means = {}
    for power in (4.0, FallbackConfig().texture_weight_power):
        cfg = TextureConfig(size=128, weight_power=power)
        tex = bake(mesh, uv_atlas(mesh, cfg), images, poses, np.ones(2, bool), cam.intrinsics,
                   cfg, voxel_m=0.01)
        inside = tex.seen & tex.on_mesh
        assert inside.mean() > 0.3
        means[power] = tex.texture[inside]
    assert means[4.0].min() >= 105 and means[4.0].max() <= 117 and means[4.0].std() > 2
    assert np.all(means[32.0] == 100)


def test_fallback_settings_are_validated_naming_the_field() -> None:
    with pytest.raises(ConfigError, match=r"fallback\.wall_margin_m"):
        FallbackConfig(wall_margin_m=0.0)
    with pytest.raises(ConfigError, match=r"fallback\.min_plane_fraction"):
        FallbackConfig(min_plane_fraction=0.0)
    with pytest.raises(ConfigError, match=r"fallback\.texture_weight_power"):
        FallbackConfig(texture_weight_power=float("nan"))


@pytest.mark.slow
def test_priors_measure_the_floor_from_triangulated_points(tmp_path: Path) -> None:
    """The default room, its mapping refused (a feature minimum above what SIFT may find) and
    its stereo surface refused (coverage 1 required): the floor prior is measured from the
    points triangulated at the estimated poses, against a wrong assumption (z = -0.5 m)."""
    cfg = dataclasses.replace(
        SMALL, sfm=SfmConfig(min_features=5000),
        fallback=FallbackConfig(min_surface_coverage=1.0, floor_z_m=-0.5))
    world = WorldConfig()
    rep = reconstruct(flight_in(world), cfg, tmp_path, evaluation_in(world))
    path = read_path(tmp_path)
    assert path is not None and path.path == "priors" and path.priors is not None
    floor = path.priors.planes[0]
    assert floor.source == "sparse points" and floor.points >= 20
    assert floor.position_m == pytest.approx(0.0, abs=0.03)  # the true floor: z = 0
    assert rep.coverage > 0.95 and rep.sfm.points > 0


@pytest.mark.slow
def test_triangulation_surface_is_kept_where_features_exist(tmp_path: Path) -> None:
    cfg = dataclasses.replace(SMALL, sfm=SfmConfig(min_features=5000))
    world = WorldConfig()
    rep = reconstruct(flight_in(world), cfg, tmp_path, evaluation_in(world))
    path = read_path(tmp_path)
    assert path is not None and path.path == "triangulation" and path.priors is None
    assert rep.sfm.mode == "triangulation" and rep.stereo.pairs > 0
    assert rep.coverage >= 0.5 and rep.resumed == StagesResumed(False, False, False, False)
