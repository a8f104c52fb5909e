"""Placing a mesh file in the world: the up axis, the similarity (fields or a 4 x 4 matrix) from
Python, YAML and the CLI, and the check that a mesh lies under the flight."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from tubeaug.cli import main
from tubeaug.configs import from_dict
from tubeaug.errors import ConfigError
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.coverage import (
    FlightArea,
    flight_area_coverage,
    require_flight_area_coverage,
)
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.meshfile import export_obj
from tubeaug.vision.worlds.placement import similarity_parts
from tubeaug.vision.worlds.room import default_room
from tubeaug.vision.worlds.world import World, WorldConfig, textured_quad

SMALL_ROOM = {"room_size": (4.0, 3.0, 2.0), "texels_per_m": 16.0}


def room_obj(folder: Path, y_up: bool = False) -> Path:
    """A small default room as OBJ; with ``y_up`` its vertices as a y-up exporter writes them."""
    path = export_obj(default_room(WorldConfig(**SMALL_ROOM)), folder, "room")
    if y_up:  # Blender's "Y up, -Z forward": (x, y, z) -> (x, z, -y)
        lines = []
        for line in path.read_text().splitlines():
            if line.startswith("v "):
                x, y, z = (float(c) for c in line.split()[1:])
                line = f"v {x:.6f} {z:.6f} {-y:.6f}"
            lines.append(line)
        path.write_text("\n".join(lines) + "\n")
    return path


def render(world: World, x: np.ndarray) -> np.ndarray:
    with Renderer(world) as r:
        return r.render_states(x).astype(int)


STATES = np.array([[0.3, -0.2, 1.2, 0, 0, 0, 0.0, 0.0], [-1.0, 0.5, 1.0, 0, 0, 0, 0.3, -0.2]])


def test_y_up_file_ends_up_with_its_floor_at_z0(tmp_path: Path) -> None:
    ref = build_world(WorldConfig(source=str(room_obj(tmp_path / "z"))))
    path = room_obj(tmp_path / "y", y_up=True)
    as_z = build_world(WorldConfig(source=str(path)))
    np.testing.assert_allclose(as_z.bounds, [[-2, 0, -1.5], [2, 2, 1.5]], atol=1e-5)
    w = build_world(WorldConfig(source=str(path), up="y"))
    np.testing.assert_allclose(w.bounds, [[-2, -1.5, 0], [2, 1.5, 2]], atol=1e-5)
    np.testing.assert_allclose(w.vertices, ref.vertices, atol=1e-5)
    a, b = render(ref, STATES), render(w, STATES)
    assert np.mean(np.abs(a - b) <= 1) > 0.999  # same views: rotated, not mirrored


def test_matrix_equals_the_scale_rotation_translation_it_stands_for(tmp_path: Path) -> None:
    path = room_obj(tmp_path, y_up=True)
    fields = WorldConfig(source=str(path), up="y", scale=0.5, rotation_deg=(10.0, -20.0, 35.0),
                         translation=(0.3, -1.2, 0.05))
    m = fields.similarity
    s, r, t = similarity_parts(m)
    assert s == pytest.approx(0.5) and np.allclose(r.T @ r, np.eye(3)) and np.allclose(t, [0.3,
                                                                                         -1.2,
                                                                                         0.05])
    by_matrix = WorldConfig(source=str(path), up="y", matrix=m.tolist())
    np.testing.assert_allclose(by_matrix.file_to_world, fields.file_to_world, atol=1e-12)
    a, b = build_world(fields), build_world(by_matrix)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-6)
    # and both are M U p: yaw 90 deg alone turns the file's +x into the world's +y
    yaw = WorldConfig(source=str(path), matrix=[0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
    np.testing.assert_allclose(yaw.file_to_world[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # a matrix printed to 6 digits is accepted
    WorldConfig(source=str(path), matrix=np.round(m, 6).tolist())


@pytest.mark.parametrize(
    ("matrix", "reason"),
    [
        (np.diag([1.0, 2.0, 1.0, 1.0]), "not a similarity"),
        ([[1, 0.3, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "non-uniform scale or shear"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
        (np.diag([1.0, 1.0, 0.0, 1.0]), "singular"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0.1, 1]], "last row must be 0 0 0 1"),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], "4 x 4"),
        (np.full((4, 4), np.nan), "finite"),
        ("eye", "4 x 4"),
    ],
)
def test_a_matrix_that_is_no_similarity_is_refused(matrix: object, reason: str) -> None:
    with pytest.raises(ConfigError, match=reason) as info:
        WorldConfig(source="room.obj", matrix=np.asarray(matrix).tolist()
                    if not isinstance(matrix, str) else matrix)
    assert info.value.field == "world.matrix"


def test_matrix_and_separate_fields_together_and_bad_up_are_refused() -> None:
    with pytest.raises(ConfigError, match="not both.*scale=2") as info:
        WorldConfig(source="room.obj", matrix=np.eye(4).tolist(), scale=2.0)
    assert info.value.field == "world.matrix"
    with pytest.raises(ConfigError, match="world.up"):
        WorldConfig(source="room.obj", up="x")  # type: ignore[arg-type]


def test_placement_from_yaml() -> None:
    text = """
    source: scan/texturedMesh.obj
    up: y
    matrix:
      - [0.0, -2.0, 0.0, 1.0]
      - [2.0,  0.0, 0.0, 0.0]
      - [0.0,  0.0, 2.0, 0.5]
      - [0.0,  0.0, 0.0, 1.0]
    """
    cfg = from_dict(WorldConfig, yaml.safe_load(text), "world")
    assert cfg.up == "y" and cfg.matrix[0] == (0.0, -2.0, 0.0, 1.0)
    hash(cfg)  # stored as tuples: configs stay hashable (the room cache relies on it)
    same = from_dict(WorldConfig, {"source": "scan/texturedMesh.obj", "up": "y", "scale": 2.0,
                                   "rotation_deg": [0, 0, 90], "translation": [1, 0, 0.5]})
    np.testing.assert_allclose(cfg.file_to_world, same.file_to_world, atol=1e-12)
    with pytest.raises(ConfigError, match="world.matrix"):
        from_dict(WorldConfig, {"source": "a.obj", "matrix": [[1, 0], [0, 1]]})


def quad_obj(folder: Path) -> Path:
    """A 2 x 2 m floor quad centred on the origin, its texture dark at v = 1 (+y)."""
    img = np.vstack([np.full((32, 64), 30, np.uint8), np.full((32, 64), 220, np.uint8)])
    return export_obj(textured_quad(np.array([-1, -1, 0.0]), np.array([2, 0, 0.0]),
                                    np.array([0, 2, 0.0]), img), folder, "quad")


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_places_the_mesh(capsys, tmp_path: Path) -> None:
    quad = str(quad_obj(tmp_path))
    state = ("--state", "0.5", "0", "1", "0", "0", "0", "0", "0")
    code, _, err = _run(capsys, "render", "--world", quad, "--scale", "2", "--rotation-deg", "0",
                        "0", "90", "--translation", "0.5", "0", "0", "--out",
                        str(tmp_path / "a.png"), *state)
    assert code == 0, err
    img = np.asarray(Image.open(tmp_path / "a.png")).astype(float)
    # yaw 90 deg: the dark +y half is now at -x, the bottom of the image
    assert img[38:56, 16:48].mean() == pytest.approx(30, abs=3)
    assert img[8:26, 16:48].mean() == pytest.approx(220, abs=3)
    m = ["0", "-2", "0", "0.5", "2", "0", "0", "0", "0", "0", "2", "0", "0", "0", "0", "1"]
    code, _, err = _run(capsys, "render", "--world", quad, "--matrix", *m, "--out",
                        str(tmp_path / "b.png"), *state)
    assert code == 0, err
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "b.png")), img)


@pytest.mark.parametrize(("extra", "field", "words"), [
    (("--matrix", *["1"] * 16), "world.matrix", "last row"),
    (("--matrix", "1", "0", "0", "0", "0", "2", "0", "0", "0", "0", "1", "0", "0", "0", "0",
      "1"), "world.matrix", "not a similarity"),
    (("--matrix", *[str(float(i % 5 == 0)) for i in range(16)], "--scale", "2"),
     "world.matrix", "not both"),
    (("--translation", "100", "0", "0"), "world.source", "covers 0.0 %"),
    (("--up", "y"), "world.source", "z [-1, 1]"),
])
def test_cli_bad_placement_is_one_line(capsys, tmp_path: Path, extra: tuple[str, ...],
                                       field: str, words: str) -> None:
    code, _, err = _run(capsys, "render", "--world", str(quad_obj(tmp_path)), *extra, "--out",
                        str(tmp_path / "x.png"))
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert field in err and words in err
    assert not (tmp_path / "x.png").exists()


def test_flight_area_coverage_measures_the_floor_under_the_figure_eight() -> None:
    def quad(x0: float, y0: float, sx: float, sy: float, z: float = 0.0) -> World:
        return textured_quad(np.array([x0, y0, z]), np.array([sx, 0, 0.0]),
                             np.array([0, sy, 0.0]), np.zeros((4, 4), np.uint8))

    assert flight_area_coverage(default_room(WorldConfig(**SMALL_ROOM))).fraction == \
        pytest.approx(12 / 32)  # a 4 x 3 m room under the 8 x 4 m figure-eight
    assert flight_area_coverage(quad(-1, -1, 2, 2)).fraction == pytest.approx(4 / 32)
    assert flight_area_coverage(quad(0, -2, 4, 4)).fraction == pytest.approx(0.5)
    assert flight_area_coverage(quad(-4, -2, 8, 4, z=2.0)).fraction == 0.0  # above the vehicle
    assert flight_area_coverage(quad(-4, -2, 8, 4, z=-20.0)).fraction == 0.0  # beyond far
    assert flight_area_coverage(quad(-4, -2, 8, 4, z=-5.0)).fraction == 1.0
    wall = textured_quad(np.array([-4, 0, 0.0]), np.array([8, 0, 0.0]), np.array([0, 0, 3.0]),
                         np.zeros((4, 4), np.uint8))
    assert flight_area_coverage(wall).fraction == 0.0  # vertical: seen from above it is a line
    area = FlightArea(x=(0.0, 1.0), y=(0.0, 1.0), spacing=0.05)
    assert flight_area_coverage(quad(0, 0, 0.5, 1), area).fraction == pytest.approx(0.5)
    far = quad(100, -1, 2, 2)
    with pytest.raises(ConfigError, match=r"covers 0.0 %.*x \[100, 102\], y \[-1, 1\]") as info:
        require_flight_area_coverage(far)
    assert info.value.field == "world.source" and "world.scale" in str(info.value)
    assert require_flight_area_coverage(quad(-1, -1, 2, 2)).fraction == pytest.approx(0.125)
