"""The envelope's lighting families: refused on an unlit world naming ``families``, a world
under the family's light (dimmed: every grey level times the family's factor), and a tiny
envelope that flies a visuomotor policy under it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from helpers import short

from tubeaug.bench.render import sample_states
from tubeaug.errors import ConfigError
from tubeaug.experiments.envelope import (
    LIGHT_FAMILIES,
    EnvelopeConfig,
    EnvelopeLevels,
    deployment_world,
    level_overrides,
    run_envelope,
)
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy, save_policy
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.lights import DIM_FACTORS, Lighting, named_lighting
from tubeaug.vision.worlds.world import WorldConfig

TASK = short(2.0)  # 20 control steps
LIT = WorldConfig(lighting="lamps_and_window")
CAM = CameraConfig().with_size(16)


def test_lighting_families_need_a_lit_world_and_levels_one_or_two() -> None:
    assert LIGHT_FAMILIES == ("light_dimmed", "light_lamp_off", "light_lamp_added",
                              "light_sun_moved", "light_shadow_over")
    with pytest.raises(ConfigError) as err:
        EnvelopeConfig(families=("light_dimmed",))  # the default world is unlit
    assert err.value.field == "families" and "unlit" in err.value.reason
    with pytest.raises(ConfigError) as err:
        EnvelopeConfig(families=("light_dimmed",), world=LIT,
                       levels=EnvelopeLevels(light_dimmed=(3.0,)))
    assert err.value.field == "levels.light_dimmed"
    no_sun = WorldConfig(lighting=Lighting(ambient=0.5))
    with pytest.raises(ConfigError) as err:
        EnvelopeConfig(families=("light_sun_moved",), world=no_sun)
    assert err.value.field == "levels.light_sun_moved" and "no sun" in err.value.reason
    for f in LIGHT_FAMILIES:  # the plant stays nominal; only the world's light changes
        assert level_overrides(TASK.flight, f, 2.0) == {}
        lit = deployment_world(LIT, f, 2.0)
        assert lit.light != LIT.light and dataclasses.replace(lit, lighting=None) == \
            dataclasses.replace(LIT, lighting=None)
    assert deployment_world(LIT, "wind", 0.25) is LIT


def test_a_dimmed_world_renders_every_grey_level_times_the_factor() -> None:
    # the example lighting at 40 %: no surface gets E >= 1, so no texel clips
    dark = WorldConfig(lighting=named_lighting("lamps_and_window").scaled(0.4))
    cam = CameraConfig()
    x = sample_states(16)
    with Renderer(dark, cam) as base, Renderer(deployment_world(dark, "light_dimmed", 1.0),
                                               cam) as dim:
        a, b = base.render_states(x).astype(float), dim.render_states(x).astype(float)
    assert a.max() < 250
    # each image is its exact value rounded twice (the 8-bit bake, then the 8-bit target) with
    # a fixed-point filter between: a grey level or so off, each; the factor is in the mean
    np.testing.assert_array_less(np.abs(b - DIM_FACTORS[0] * a), 2.5)
    assert b.mean() / a.mean() == pytest.approx(DIM_FACTORS[0], abs=0.005)


def test_a_tiny_envelope_flies_a_policy_under_a_lighting_family(tmp_path: Path) -> None:
    tiny = PolicyConfig(image_size=16, conv_channels=(4, 8, 8, 4), hidden=(16, 16))
    policy = save_policy(VisuomotorPolicy(tiny), tmp_path / "tiny.pt")
    cfg = EnvelopeConfig(out=tmp_path / "env", policies={"untrained": policy},
                         families=("light_dimmed",), levels=EnvelopeLevels(light_dimmed=(2.0,)),
                         eval_episodes=1, task=TASK, world=LIT, camera=CAM, workers=1)
    records = run_envelope(cfg, say=lambda _m: None)
    assert [(r.method, r.family, r.level, str(r.domain)) for r in records] == [
        ("expert", "light_dimmed", 2.0, "noise+wind"),
        ("untrained", "light_dimmed", 2.0, "noise+wind")]
    assert (tmp_path / "env" / "light_dimmed" / "2" / "untrained" / "record.json").is_file()
    assert named_lighting("lamps_and_window").scaled(DIM_FACTORS[1]) == \
        deployment_world(LIT, "light_dimmed", 2.0).light


def test_camera_families_fly_the_policy_files_own_camera_changed(tmp_path: Path) -> None:
    from tubeaug.experiments.envelope import CAMERA_SETTING_FAMILIES, deployment_camera
    from tubeaug.vision.camera.model import CameraModel

    tiny = PolicyConfig(image_size=16, conv_channels=(4, 8, 8, 4), hidden=(16, 16))
    ideal = save_policy(VisuomotorPolicy(tiny), tmp_path / "ideal.pt")
    with pytest.raises(ConfigError) as err:
        deployment_camera(ideal, "camera_latency", 1.0)
    assert err.value.field == "families" and "ideal pinhole" in err.value.reason
    assert deployment_camera(ideal, "wind", 0.1) is None
    real = VisuomotorPolicy(tiny)
    model = CameraModel()
    real.camera = {"model": model.to_mapping(),
                   "policy_view": {"fov_deg": 100.0, "width": 16, "height": 16}}
    path = save_policy(real, tmp_path / "real.pt")
    assert deployment_camera(path, "wind", 0.1) == model
    late = deployment_camera(path, "camera_latency", 2.0)
    assert late is not None and late.sensor.latency_s == pytest.approx(0.1)
    assert "camera_compression" in CAMERA_SETTING_FAMILIES
    with pytest.raises(ConfigError) as err:  # before any work: the ideal file has no camera
        run_envelope(EnvelopeConfig(out=tmp_path / "e", policies={"ideal": ideal},
                                    families=("camera_defocus",), task=TASK, camera=CAM),
                     say=lambda _m: None)
    assert err.value.field == "families"
    cfg = EnvelopeConfig(out=tmp_path / "env", policies={"real": path},
                         families=("camera_mounting",),
                         levels=EnvelopeLevels(camera_mounting=(2.0,)), eval_episodes=1,
                         task=TASK, camera=CAM, workers=1)
    records = run_envelope(cfg, say=lambda _m: None)
    assert [(r.method, r.family, r.level) for r in records] == [
        ("expert", "camera_mounting", 2.0), ("real", "camera_mounting", 2.0)]
