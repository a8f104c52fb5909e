"""The files a mesh file refers to: OBJ material libraries (MTL) and their materials, a PLY's
texture images, a text glTF's buffers and images. Each is checked to exist before loading.

MTL (Wavefront): ``newmtl NAME`` starts a material; ``Kd r g b`` is its diffuse colour in [0, 1];
``map_Kd [options] FILE`` its diffuse texture, relative to the MTL's folder. Options before the
file name (``-o``, ``-s``, ``-t`` with 1-3 numbers; ``-mm`` with 2; ``-blendu``, ``-blendv``,
``-boost``, ``-bm``, ``-cc``, ``-clamp``, ``-imfchan``, ``-texres``, ``-type`` with 1) are
skipped; those that would move the texture (``-o``, ``-s``, ``-t``) are reported so the loader
can warn that they are ignored. Meshroom writes one material per UDIM tile, each with
``map_Kd texture_10XX.png`` (or .jpg/.exr).

PLY: OpenMVS writes ``comment TextureFile NAME`` per texture (several when the atlas is split),
per-face ``texcoord`` lists and, with several textures, a per-face ``texnumber``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from tubeaug.errors import ConfigError

FIELD = "world.source"
_MAP_ARGS = {"-blendu": 1, "-blendv": 1, "-boost": 1, "-bm": 1, "-cc": 1, "-clamp": 1,
             "-imfchan": 1, "-texres": 1, "-type": 1, "-mm": 2}
_MAP_VECTOR_ARGS = ("-o", "-s", "-t")


def fail(path: Path, reason: str) -> ConfigError:
    """The ConfigError for ``world.source`` naming ``path`` and the reason."""
    return ConfigError(FIELD, f"{path}: {reason}")


@dataclass(frozen=True)
class MtlMaterial:
    """One material of an MTL file.

    Attributes:
        name: the ``newmtl`` name (what ``usemtl`` refers to).
        kd: diffuse colour (r, g, b) in [0, 1], or None where the MTL gives none.
        map_kd: the diffuse texture image (resolved, existing), or None.
        ignored_options: ``map_Kd`` options that move or scale the texture (``-o``, ``-s``,
            ``-t``), which the loader does not apply.
    """

    name: str
    kd: tuple[float, float, float] | None = None
    map_kd: Path | None = None
    ignored_options: tuple[str, ...] = ()


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _resolve(folder: Path, name: str) -> Path | None:
    """An existing file ``name`` relative to ``folder`` (Windows separators tolerated)."""
    for candidate in (name, name.replace("\\", "/")):
        p = Path(candidate).expanduser()
        p = p if p.is_absolute() else folder / p
        if p.is_file():
            return p
    return None


def _map_file(argument: str) -> tuple[str, tuple[str, ...]]:
    """(file name, options that move the texture) of a ``map_Kd`` line's argument."""
    tokens = argument.split()
    i, moved = 0, []
    while i < len(tokens) - 1 and tokens[i].lower() in (*_MAP_ARGS, *_MAP_VECTOR_ARGS):
        opt = tokens[i].lower()
        i += 1
        if opt in _MAP_ARGS:
            i += _MAP_ARGS[opt]
        else:
            n = 0
            while n < 3 and i < len(tokens) - 1 and _is_number(tokens[i]):
                i, n = i + 1, n + 1
            moved.append(opt)
    return " ".join(tokens[i:]), tuple(moved)


def parse_mtl(mtl: Path, owner: Path) -> dict[str, MtlMaterial]:
    """The materials of ``mtl`` by name; every texture they name must exist.

    Raises:
        ConfigError: naming ``owner`` (the OBJ), the MTL and the missing texture.
    """
    materials: dict[str, MtlMaterial] = {}
    current: dict | None = None

    def close() -> None:
        if current is not None:
            materials[current["name"]] = MtlMaterial(**current)

    for raw in mtl.read_text(errors="replace").splitlines():
        tokens = raw.strip().split(None, 1)
        if len(tokens) != 2:
            continue
        key, rest = tokens[0].lower(), tokens[1].strip()
        if key == "newmtl":
            close()
            current = {"name": rest}
        elif current is None:
            continue
        elif key == "kd":
            values = rest.split()
            if values and all(_is_number(v) for v in values[:3]):  # not "Kd spectral ..."
                rgb = [float(v) for v in values[:3]]
                current["kd"] = tuple(rgb * 3)[:3] if len(rgb) == 1 else tuple(rgb)
        elif key == "map_kd":
            path = _resolve(mtl.parent, rest)  # a name that itself starts with '-' or has spaces
            name, moved = (rest, ()) if path is not None else _map_file(rest)
            path = path or _resolve(mtl.parent, name)
            if path is None:
                raise fail(owner, f"material library '{mtl.name}' references texture '{name}', "
                                  f"which does not exist (looked for {mtl.parent / name})")
            current["map_kd"], current["ignored_options"] = path, moved
    close()
    return materials


def obj_materials(obj: Path) -> dict[str, MtlMaterial]:
    """All materials of the MTL libraries an OBJ names (``mtllib``), which must all exist.

    Raises:
        ConfigError: a missing library or texture, naming both files.
    """
    materials: dict[str, MtlMaterial] = {}
    # only the mtllib lines (a reconstruction's OBJ has millions of others)
    for match in re.finditer(rb"^[ \t]*mtllib[ \t]+([^\r\n]+)", obj.read_bytes(), re.MULTILINE):
        rest = match.group(1).decode("utf-8", errors="replace").strip()
        # one name with spaces, or several names (the OBJ specification allows both)
        names = [rest] if _resolve(obj.parent, rest) is not None else rest.split()
        for name in names:
            mtl = _resolve(obj.parent, name)
            if mtl is None:
                raise fail(obj, f"material library '{name}' does not exist "
                                f"(looked for {obj.parent / name})")
            materials.update(parse_mtl(mtl, obj))
    return materials


def ply_texture_files(ply: Path) -> list[Path]:
    """The texture images a PLY header names (``comment TextureFile NAME``), in order.

    Raises:
        ConfigError: a named texture that does not exist.
    """
    names = []
    with ply.open("rb") as f:
        for _ in range(10_000):  # a header is a few dozen lines
            line = f.readline()
            if not line or line.strip() == b"end_header":
                break
            text = line.decode("utf-8", errors="replace").strip()
            tokens = text.split(None, 2)
            if len(tokens) == 3 and tokens[0] == "comment" and tokens[1].lower() == "texturefile":
                names.append(tokens[2].strip())
    files = []
    for name in names:
        path = _resolve(ply.parent, name)
        if path is None:
            raise fail(ply, f"names texture file '{name}', which does not exist "
                            f"(looked for {ply.parent / name})")
        files.append(path)
    return files


def check_gltf_references(path: Path) -> None:
    """Every external buffer and image URI of a text glTF must exist."""
    try:
        doc = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as e:
        raise fail(path, f"is not a valid glTF (JSON) file: {e}") from None
    for kind in ("buffers", "images"):
        for item in doc.get(kind, []):
            uri = item.get("uri")
            if uri and not uri.startswith("data:") and not (path.parent / uri).is_file():
                raise fail(path, f"references {kind[:-1]} '{uri}', which does not exist "
                                 f"(looked for {path.parent / uri})")
