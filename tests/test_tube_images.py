"""Where the tube samples' images come from: one tagged type, its validation, the old keys of
learn's configuration converted on read (an older run folder resumes), the CLI shortcuts."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tubeaug.cli import _with_augment_views, _with_augment_world
from tubeaug.configs import load_config
from tubeaug.errors import ConfigError
from tubeaug.experiments.learn import LearnConfig, _claim
from tubeaug.experiments.tube_images import TubeImages
from tubeaug.io import dumps, from_dict, to_jsonable
from tubeaug.reconstruction.config import ReconstructionSetup
from tubeaug.vision.worlds.world import Degradation, WorldConfig

HOLES = Degradation(holes=0.3, max_edge_m=0.5)
MESH = WorldConfig(source="room.obj")


@pytest.mark.parametrize(("fields", "field"), [
    ({"kind": "mesh"}, "tube_images.world"),
    ({"kind": "true", "world": MESH}, "tube_images.world"),
    ({"kind": "degraded"}, "tube_images.degrade"),
    ({"kind": "reconstruction", "degrade": HOLES}, "tube_images.degrade"),
    ({"kind": "true", "views": "frames"}, "tube_images.views"),
    ({"kind": "mesh", "world": MESH, "views": "frames"}, "tube_images.views"),
    ({"kind": "room"}, "tube_images.kind"),
], ids=lambda v: str(v))
def test_each_kind_takes_exactly_the_fields_it_needs(fields: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError) as err:
        TubeImages(**fields)
    assert err.value.field == field


def test_each_kind_gives_its_augmentation_world() -> None:
    room = WorldConfig()
    assert TubeImages().augment_world(room, None) is None  # the deployment world itself
    assert TubeImages(kind="mesh", world=MESH).augment_world(room, None) == MESH
    assert TubeImages(kind="degraded", degrade=HOLES).augment_world(room, None) == WorldConfig(
        degrade=HOLES)
    recon = TubeImages(kind="reconstruction", views="frames")
    assert recon.augment_world(room, "m.obj") == WorldConfig(source="m.obj")
    with pytest.raises(ConfigError, match="needs the run's reconstruction"):
        recon.augment_world(room, None)


def _old_layout(cfg: LearnConfig, **old: Any) -> dict[str, Any]:
    """``cfg`` as a config.json written before TubeImages: its old keys instead."""
    data = to_jsonable(cfg)
    del data["tube_images"]
    data.pop("reconstruct")
    data.update(old)
    return data


@pytest.mark.parametrize(("old", "images"), [
    ({"augment_world": None, "reconstruct": None, "augment_views": "mesh"}, TubeImages()),
    ({"augment_world": to_jsonable(MESH), "reconstruct": None, "augment_views": "mesh"},
     TubeImages(kind="mesh", world=MESH)),
    ({"augment_world": None, "reconstruct": {}, "augment_views": "frames"},
     TubeImages(kind="reconstruction", views="frames")),
    ({"reconstruct": {}}, TubeImages(kind="reconstruction")),
], ids=["true", "mesh", "frames", "reconstruct"])
def test_learns_old_keys_convert_on_read(old: dict[str, Any], images: TubeImages) -> None:
    cfg = from_dict(LearnConfig, _old_layout(LearnConfig(), **old))
    assert cfg.tube_images == images and cfg.reconstruct == ReconstructionSetup()


def test_old_keys_that_contradict_each_other_are_refused() -> None:
    with pytest.raises(ConfigError, match="augment_world: give an augmentation world or "
                                          "reconstruct one, not both"):
        from_dict(LearnConfig, _old_layout(LearnConfig(), augment_world=to_jsonable(MESH),
                                           reconstruct={}))


def test_every_learn_preset_reads_as_its_old_layout_did() -> None:
    quick = load_config(LearnConfig, "learn", "quick")
    ideal = load_config(LearnConfig, "learn", "ideal")
    true_room = load_config(LearnConfig, "learn", "true_room")
    assert quick.tube_images == TubeImages(kind="reconstruction", camera="pinhole")
    assert ideal.tube_images == TubeImages(kind="reconstruction")
    # a tagged section that names another kind replaces the base's, it does not merge into it
    assert true_room.tube_images == TubeImages()
    # the old forms users wrote still read, also over a preset in the new one (the old layout
    # knew only the ideal camera's images)
    old = from_dict(LearnConfig, _old_layout(ideal, reconstruct={}))
    assert old == ideal


def test_a_run_folder_written_in_the_old_layout_resumes_and_another_is_refused(
        tmp_path: Path) -> None:
    cfg = LearnConfig(out=tmp_path / "run", tube_images=TubeImages(kind="reconstruction"))
    (tmp_path / "run").mkdir()
    stamp = tmp_path / "run" / "config.json"
    stamp.write_text(json.dumps(_old_layout(cfg, augment_world=None, reconstruct=to_jsonable(
        ReconstructionSetup()), augment_views="mesh"), indent=2, sort_keys=True) + "\n")
    _claim(cfg)
    assert stamp.read_text() == dumps(cfg) + "\n"  # rewritten in today's layout
    stamp.write_text(json.dumps(_old_layout(cfg, augment_world=None, reconstruct=None)))
    with pytest.raises(ConfigError, match="holds results of another configuration"):
        _claim(cfg)


def test_the_cli_shortcuts_map_onto_tube_images() -> None:
    quick = load_config(LearnConfig, "learn", "quick")
    meshed = _with_augment_world(quick, "room.obj")
    assert meshed.tube_images == TubeImages(kind="mesh", world=MESH)
    assert _with_augment_views(quick, "frames").tube_images == TubeImages(
        kind="reconstruction", views="frames", camera="pinhole")
    assert _with_augment_views(quick, "mesh").tube_images == quick.tube_images
    with pytest.raises(ConfigError, match="tube_images.views"):
        _with_augment_views(meshed, "frames")
