"""The main job refuses inputs that cannot work before it starts any work."""

from __future__ import annotations

from pathlib import Path

import pytest

from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import ConfigError
from tubeaug.experiments.learn import LearnConfig, require_augmentation_coverage, run_learn
from tubeaug.experiments.tube_images import TubeImages
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.worlds.world import WorldConfig


def _floor_obj(path: Path, x0: float) -> Path:
    """A 10 m x 6 m grey floor quad (a diffuse MTL colour) whose corner is at (x0, -3, 0)."""
    path.with_suffix(".mtl").write_text("newmtl grey\nKd 0.5 0.5 0.5\n")
    path.write_text("\n".join([
        f"mtllib {path.with_suffix('.mtl').name}", "usemtl grey",
        f"v {x0} -3 0", f"v {x0 + 10} -3 0", f"v {x0 + 10} 3 0", f"v {x0} 3 0",
        "f 1 2 3", "f 1 3 4"]) + "\n")
    return path


def test_a_world_under_the_flight_passes_and_one_a_kilometre_away_is_refused(
        tmp_path: Path) -> None:
    windows = build_task(TaskConfig()).windows
    near = WorldConfig(source=str(_floor_obj(tmp_path / "near.obj", -5.0)))
    require_augmentation_coverage(near, windows, CameraConfig())
    far = WorldConfig(source=str(_floor_obj(tmp_path / "far.obj", 1000.0)))
    with pytest.raises(ConfigError, match="tube_images.world.source"):
        require_augmentation_coverage(far, windows, CameraConfig())


def test_learn_refuses_it_before_training(tmp_path: Path) -> None:
    far = WorldConfig(source=str(_floor_obj(tmp_path / "far.obj", 1000.0)))
    cfg = LearnConfig(methods=("vsa-2+bc",), out=tmp_path / "run",
                      tube_images=TubeImages(kind="mesh", world=far))
    with pytest.raises(ConfigError, match="tube_images.world.source"):
        run_learn(cfg, progress=False)
    assert not (tmp_path / "run" / "vsa-2+bc").exists()  # no method was started


def test_reconstruct_places_the_world_as_render_does(tmp_path: Path) -> None:
    """A Y-up mesh in centimetres: refused as it is (it lies far from the flight), accepted once
    placed with --up y --scale 0.01 (checked on the placed world's coverage)."""
    from tubeaug.cli import _placed_world
    from tubeaug.vision.worlds.coverage import require_flight_area_coverage
    from tubeaug.vision.worlds.loader import build_world

    path = tmp_path / "room_cm.obj"
    path.with_suffix(".mtl").write_text("newmtl grey\nKd 0.5 0.5 0.5\n")
    corners = [(-500, 0, -300), (500, 0, -300), (500, 0, 300), (-500, 0, 300)]  # y up, cm
    path.write_text("\n".join(["mtllib room_cm.mtl", "usemtl grey",
                               *(f"v {x} {y} {z}" for x, y, z in corners),
                               "f 1 3 2", "f 1 4 3"]) + "\n")
    raw = _placed_world(str(path), "z", 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)
    with pytest.raises(ConfigError, match="world.source"):
        require_flight_area_coverage(build_world(raw))
    placed = _placed_world(str(path), "y", 0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), None)
    assert require_flight_area_coverage(build_world(placed)).fraction > 0.9
    from tubeaug.cli import main

    # the command refuses it before any flight: exit code 2, nothing written
    assert main(["reconstruct", "--out", str(tmp_path / "r"), "--world", str(path)]) == 2
    assert not (tmp_path / "r").exists()
