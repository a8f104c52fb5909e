"""The layout of the split packages: sub-packages in one order, no re-exports, one ImageSource.

``tubeaug.vision``: ``camera``, ``textures`` < ``worlds`` < ``render`` < ``onboard``, ``sheets``.
``tubeaug.learning``: ``data`` < ``networks`` < ``training``, ``deployment`` < ``imitation``.
``tubeaug.reconstruction``: the image-based renderer ``frames`` takes only the ray-cast scene
and the input records (images and poses) from the rest of the package, and the photogrammetry
pipeline never imports ``frames``.

A sub-package may import itself and the ones of a lower level; its ``__init__`` holds only a
docstring.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "tubeaug"
#: package -> level of each of its parts; an import must not go to the same level or higher
#: in another part.
ORDERS: dict[str, dict[str, int]] = {
    "vision": {"camera": 0, "textures": 0, "worlds": 1, "render": 2, "onboard": 3,
               "sheets": 3},
    "learning": {"data": 0, "networks": 1, "training": 2, "deployment": 2, "imitation": 3},
}


def package_imports(path: Path, package: str) -> set[str]:
    """The ``tubeaug.<package>.*`` modules imported by ``path`` (absolute imports only)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.startswith(f"tubeaug.{package}.")}


def part_of(package: str, module_or_path: str) -> str:
    """``tubeaug.vision.worlds.world`` or ``worlds/world.py`` -> ``worlds``."""
    rest = module_or_path.removeprefix(f"tubeaug.{package}.").replace("/", ".")
    return rest.split(".")[0].removesuffix(".py")


def allowed(package: str, me: str, target: str) -> bool:
    """Whether part ``me`` of ``package`` may import the module ``target``."""
    order = ORDERS[package]
    other = part_of(package, target)
    return other == me or order[other] < order[me]


#: what the image-based renderer may take from the rest of tubeaug.reconstruction
FRAMES_MAY_IMPORT = {"tubeaug.reconstruction.raycast", "tubeaug.reconstruction.records"}


@pytest.mark.parametrize("package", sorted(ORDERS))
def test_every_module_belongs_to_a_known_part(package: str) -> None:
    root = PACKAGE / package
    parts = {part_of(package, str(p.relative_to(root))) for p in root.rglob("*.py")
             if p.name != "__init__.py" or p.parent != root}
    assert parts == set(ORDERS[package])


@pytest.mark.parametrize("package", sorted(ORDERS))
def test_sub_packages_import_only_their_own_level_or_below(package: str) -> None:
    root = PACKAGE / package
    wrong = []
    for path in sorted(root.rglob("*.py")):
        if path == root / "__init__.py":
            continue
        me = part_of(package, str(path.relative_to(root)))
        for target in package_imports(path, package):
            if not allowed(package, me, target):
                wrong.append(f"{path.relative_to(PACKAGE)} -> {target}")
    assert not wrong, f"{package} sub-packages import sideways or upwards:\n" + "\n".join(wrong)


def test_the_checker_refuses_upward_and_sideways_imports() -> None:
    assert part_of("vision", "tubeaug.vision.render.renderer") == part_of(
        "vision", "render/renderer.py") == "render"
    assert not allowed("vision", "worlds", "tubeaug.vision.render.renderer")  # upwards
    assert not allowed("vision", "camera", "tubeaug.vision.textures.mosaic")  # sideways
    assert not allowed("learning", "training", "tubeaug.learning.deployment.inference")
    assert allowed("vision", "render", "tubeaug.vision.worlds.world")
    assert allowed("learning", "imitation", "tubeaug.learning.deployment.agents")


def test_the_image_based_renderer_stands_apart_from_the_pipeline() -> None:
    root = PACKAGE / "reconstruction"
    frames = {f"tubeaug.reconstruction.frames.{p.stem}" for p in (root / "frames").glob("*.py")}
    wrong = []
    for path in sorted(root.rglob("*.py")):
        inside = path.parent.name == "frames"
        for target in package_imports(path, "reconstruction"):
            in_frames = target in frames or target == "tubeaug.reconstruction.frames"
            if inside and not in_frames and target not in FRAMES_MAY_IMPORT:
                wrong.append(f"{path.relative_to(PACKAGE)} -> {target}")
            if not inside and in_frames:
                wrong.append(f"{path.relative_to(PACKAGE)} -> {target}")
    assert not wrong, "reconstruction/frames and the pipeline are entangled:\n" + "\n".join(wrong)


@pytest.mark.parametrize("package", [*sorted(ORDERS), "reconstruction"])
def test_sub_package_inits_hold_only_a_docstring(package: str) -> None:
    for init in sorted((PACKAGE / package).glob("*/__init__.py")):
        body = ast.parse(init.read_text()).body
        assert len(body) == 1 and isinstance(body[0], ast.Expr), f"{init} re-exports names"


def test_image_source_is_defined_once() -> None:
    defined = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = (node.targets if isinstance(node, ast.Assign)
                       else [node.target] if isinstance(node, ast.AnnAssign)
                       else [])
            if any(isinstance(t, ast.Name) and t.id == "ImageSource" for t in targets):
                defined.append(str(path.relative_to(PACKAGE)))
    assert defined == ["vision/camera/pinhole.py"]
