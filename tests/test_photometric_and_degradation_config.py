"""A deployment camera's photometric difference, and degradations declared in a world config."""

from __future__ import annotations

import numpy as np
import pytest

from tubeaug.errors import ConfigError
from tubeaug.io import from_dict
from tubeaug.vision.camera.photometric import Photometric, photometric_source
from tubeaug.vision.worlds.degrade import surface_area
from tubeaug.vision.worlds.loader import build_world
from tubeaug.vision.worlds.world import Degradation, WorldConfig

RAMP = np.tile(np.arange(0, 256, 4, dtype=np.uint8), (64, 1))[None]  # (1, 64, 64)


def test_the_identity_camera_changes_nothing() -> None:
    assert Photometric().identity
    np.testing.assert_array_equal(Photometric().apply(RAMP), RAMP)


def test_gain_gamma_offset_follow_their_formula() -> None:
    out = Photometric(gain=0.5, gamma=2.0, offset=10).apply(RAMP).astype(float)
    x = RAMP.astype(float) / 255
    np.testing.assert_allclose(out, np.clip(np.rint(255 * 0.5 * x ** 2 + 10), 0, 255), atol=1)
    assert (Photometric(gain=1.5).apply(RAMP) >= RAMP).all()  # brighter, clipped at white


def test_blur_smooths_and_noise_is_seeded() -> None:
    blurred = Photometric(blur_px=2.0).apply(RAMP).astype(float)
    assert np.abs(np.diff(blurred, axis=-1)).max() <= np.abs(np.diff(RAMP.astype(float))).max()
    a = Photometric(noise=5.0, seed=3).apply(RAMP)
    b = Photometric(noise=5.0, seed=3).apply(RAMP)
    np.testing.assert_array_equal(a, b)
    assert 3.0 < np.std(a.astype(float) - RAMP) < 7.0
    src = photometric_source(lambda x: np.repeat(RAMP, len(x), 0), Photometric(noise=5.0))
    first, second = src(np.zeros((1, 8))), src(np.zeros((1, 8)))
    assert not np.array_equal(first, second)  # a noise stream, not the same frame twice
    with pytest.raises(ConfigError, match="photometric.gain"):
        Photometric(gain=0)


def test_a_degradation_in_the_world_config_removes_the_asked_area() -> None:
    room = build_world(WorldConfig())
    holed = build_world(WorldConfig(degrade=Degradation(holes=0.2, max_edge_m=0.5)))
    assert surface_area(holed) == pytest.approx(0.8 * surface_area(room), rel=0.02)
    assert build_world(WorldConfig(degrade=Degradation(holes=0.2, max_edge_m=0.5))) is holed
    cfg = from_dict(WorldConfig, {"degrade": {"holes": 0.2, "max_edge_m": 0.5}})
    assert cfg == WorldConfig(degrade=Degradation(holes=0.2, max_edge_m=0.5))
    with pytest.raises(ConfigError, match="degrade.holes"):
        Degradation(holes=1.5)
