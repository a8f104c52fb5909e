"""Lighting in config files: a world's lighting by name or as a full mapping in any preset
that holds a WorldConfig, read back equal from its JSON record, bad values refused with one
ConfigError naming the dotted field."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tubeaug.configs import load_config
from tubeaug.errors import ConfigError
from tubeaug.experiments.envelope import EnvelopeConfig
from tubeaug.experiments.learn import LearnConfig
from tubeaug.io import dumps, from_dict
from tubeaug.vision.worlds.lights import Lighting, PointLamp, Sun, named_lighting
from tubeaug.vision.worlds.world import WorldConfig

MAPPING = """
world:
  lighting:
    ambient: 0.25
    suns: [{direction: [0.0, 0.6, 0.8], irradiance: 0.5, name: noon}]
    lamps: [{position: [1.0, 2.0, 3.0], intensity: 4.0, axis: [0, 0, -1]}]
"""


def _file(tmp_path: Path, text: str, base: str = "quick") -> Path:
    path = tmp_path / "cfg.yaml"
    path.write_text(f"base: {base}\n{text}")
    return path


def test_a_named_lighting_and_a_mapping_load_from_presets(tmp_path: Path) -> None:
    assert WorldConfig().lighting is None  # the default world stays unlit
    named = load_config(EnvelopeConfig, "envelope", config=_file(
        tmp_path, "world: {lighting: lamps_and_window, room_size: [10, 6, 3]}", "standard"))
    assert named.world.light == named_lighting("lamps_and_window", (10.0, 6.0, 3.0))
    learn = load_config(LearnConfig, "learn", config=_file(tmp_path, MAPPING))
    assert learn.world.light == Lighting(
        ambient=0.25, suns=(Sun((0.0, 0.6, 0.8), 0.5, name="noon"),),
        lamps=(PointLamp((1.0, 2.0, 3.0), 4.0, (0.0, 0.0, -1.0)),))


@pytest.mark.parametrize("lighting", ["lamps_and_window", None])
def test_a_world_reads_back_equal_from_its_json_record(lighting: str | None) -> None:
    world = WorldConfig(lighting=lighting, room_size=(9.0, 7.0, 3.0))
    assert from_dict(WorldConfig, json.loads(dumps(world)), "world") == world
    cfg = EnvelopeConfig(world=world)
    assert from_dict(EnvelopeConfig, json.loads(dumps(cfg))) == cfg


@pytest.mark.parametrize(("text", "field"), [
    ("world: {lighting: disco}", "world.lighting"),
    ("world: {lighting: 3}", "world.lighting"),
    ("world: {lighting: {ambiant: 1.0}}", "world.lighting.ambiant"),
    ("world: {lighting: {ambient: -0.5}}", "world.lighting.ambient"),
    ("world: {lighting: {lamps: [{position: [0, 0, -1]}]}}", "world.lighting.lamps[0].position"),
    ("world: {lighting: {lamps: [{intensity: .inf}]}}", "world.lighting.lamps[0].intensity"),
    ("world: {lighting: {suns: [{irradiance: .nan}]}}", "world.lighting.suns[0].irradiance"),
    ("world: {lighting: {suns: [{direction: [1, 0, -1]}]}}",
     "world.lighting.suns[0].direction"),
    ("world: {lighting: {area_lamps: [{centre: [0, 0, 0.1], edge_v: [0, 0, 1]}]}}",
     "world.lighting.area_lamps[0].centre"),
])
def test_bad_lighting_in_a_file_is_one_error_naming_the_dotted_field(
        tmp_path: Path, text: str, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_config(LearnConfig, "learn", config=_file(tmp_path, text))
    assert err.value.field == field
