"""The layout of ``tubeaug.vision``: sub-packages in one order, no re-exports, one ImageSource.

The sub-packages import one another in the order ``camera``, ``textures`` < ``worlds`` <
``render`` < ``sheets`` (a sub-package may import itself and the ones before it), their
``__init__`` files hold only a docstring, and the image source type is defined once in the
package tree.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "tubeaug"
VISION = PACKAGE / "vision"
#: Level of each part of tubeaug.vision; an import must not go to a higher level.
ORDER = {"camera": 0, "textures": 0, "worlds": 1, "render": 2, "sheets": 3}


def vision_imports(path: Path) -> set[str]:
    """The ``tubeaug.vision.*`` modules imported by ``path`` (absolute imports only)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.startswith("tubeaug.vision.")}


def part_of(module_or_path: str) -> str:
    """``tubeaug.vision.worlds.world`` or ``worlds/world.py`` -> ``worlds``."""
    rest = module_or_path.removeprefix("tubeaug.vision.").replace("/", ".")
    return rest.split(".")[0].removesuffix(".py")


def allowed(me: str, target: str) -> bool:
    """Whether part ``me`` may import the vision module ``target``."""
    other = part_of(target)
    return other == me or ORDER[other] < ORDER[me]


def test_every_vision_module_belongs_to_a_known_part() -> None:
    parts = {part_of(str(p.relative_to(VISION))) for p in VISION.rglob("*.py")
             if p.name != "__init__.py" or p.parent != VISION}
    assert parts == set(ORDER)


def test_sub_packages_import_only_their_own_level_or_below() -> None:
    wrong = []
    for path in sorted(VISION.rglob("*.py")):
        me = part_of(str(path.relative_to(VISION)))
        if path == VISION / "__init__.py":
            continue
        for target in vision_imports(path):
            if not allowed(me, target):
                wrong.append(f"{path.relative_to(PACKAGE)} -> {target}")
    assert not wrong, "vision sub-packages import sideways or upwards:\n" + "\n".join(wrong)


def test_the_checker_refuses_upward_and_sideways_imports() -> None:
    assert part_of("tubeaug.vision.render.renderer") == part_of("render/renderer.py") == "render"
    assert not allowed("worlds", "tubeaug.vision.render.renderer")  # upwards
    assert not allowed("camera", "tubeaug.vision.textures.mosaic")  # sideways, same level
    assert allowed("render", "tubeaug.vision.worlds.world")
    assert allowed("worlds", "tubeaug.vision.worlds.meshops")


def test_sub_package_inits_hold_only_a_docstring() -> None:
    for init in sorted(VISION.glob("*/__init__.py")):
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

