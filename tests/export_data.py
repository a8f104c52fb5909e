"""A small tubeaug dataset for the export tests: two demonstrations with images, two sample
blocks (one drawn around each demonstration)."""

from __future__ import annotations

from pathlib import Path

from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import fake_demonstration, fake_samples

CONFIG = {"method": "vsa-3+bc", "expert": {"dt": 0.1}}
SEEDS = [11, 12, 5, 6]


def make_dataset(folder: Path, images: bool = True, size: int = 16) -> Path:
    d0 = fake_demonstration(12, seed=11, image_size=size, images=images)
    d1 = fake_demonstration(7, seed=12, image_size=size, images=images, domain="noise+wind")
    s0 = fake_samples(d0, 3, seed=5)
    s1 = fake_samples(d1, 2, seed=6)
    return write_dataset(folder / "demos.h5", [d0, d1], [(s0, 0), (s1, 1)], config=CONFIG,
                         seeds=SEEDS)
