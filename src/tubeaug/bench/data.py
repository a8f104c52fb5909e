"""Dataset storage: HDF5 compression filters for 64x64 uint8 camera images, in one process.

Images are rendered from the default world along the figure-eight with tube-sized perturbations
(what augmentation stores); if no EGL device is available, 64x64 crops of scikit-image's
photographs stand in (``rendered`` = 0). For each filter (none, LZF, gzip 1 and 4), chunked by
256 images as :class:`~tubeaug.learning.data.store.DatasetWriter` does:

- ``<f>_ratio``: uncompressed / stored bytes;
- ``<f>_write_mb_s``: writing the whole stack [MB/s of raw images];
- ``<f>_read_mb_s``: reading it back in full;
- ``<f>_chunk_read_us_per_image``: decoding randomly chosen chunks, per image (what a lazy
  training reader pays).

Also ``reference_lzf_ratio``: compression of float32 reference windows repeated S = 100 times,
as in augmented samples (each window is stored once per sample).
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from tubeaug.trajectories.lemniscate import Lemniscate
from tubeaug.vision.render.renderer import Renderer

#: h5py create_dataset options of each compression filter.
FILTERS: dict[str, dict[str, str | int]] = {
    "none": {}, "lzf": {"compression": "lzf"},
    "gzip1": {"compression": "gzip", "compression_opts": 1},
    "gzip4": {"compression": "gzip", "compression_opts": 4}}


def _rendered(n: int, seed: int) -> np.ndarray | None:
    rng = np.random.default_rng(seed)
    traj = Lemniscate()
    x = traj.states(rng.uniform(0, traj.duration, n))
    x += rng.uniform(-1, 1, x.shape) * np.array([0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.05, 0.05])
    try:
        with Renderer() as r:
            return r.render_states(x)[:, None]
    except Exception:  # no EGL device, or any renderer failure: fall back to photographs
        return None


def _photos(n: int, seed: int) -> np.ndarray:
    from skimage import data
    from skimage.color import rgb2gray
    from skimage.transform import resize

    sources = [data.camera(), rgb2gray(data.astronaut()) * 255, rgb2gray(data.coffee()) * 255]
    rng = np.random.default_rng(seed)
    out = np.empty((n, 1, 64, 64), dtype=np.uint8)
    for i in range(n):
        src = sources[i % len(sources)]
        side = int(rng.integers(64, 256))
        r0 = int(rng.integers(0, src.shape[0] - side))
        c0 = int(rng.integers(0, src.shape[1] - side))
        out[i, 0] = resize(src[r0:r0 + side, c0:c0 + side], (64, 64), preserve_range=True,
                           anti_aliasing=True).astype(np.uint8)
    return out


def run(n_images: int = 3000, chunk_rows: int = 256, seed: int = 0) -> dict[str, float]:
    """Compare the filters on ``n_images`` images; returns a flat dict of numbers."""
    images = _rendered(n_images, seed)
    out: dict[str, float] = {"rendered": float(images is not None), "n_images": float(n_images)}
    if images is None:
        images = _photos(n_images, seed)
    raw = images.nbytes
    rng = np.random.default_rng(seed)
    n_chunks = -(-n_images // chunk_rows)
    with tempfile.TemporaryDirectory(prefix="tubeaug-bench-") as tmp:
        for name, opts in FILTERS.items():
            path = Path(tmp) / f"{name}.h5"
            t0 = time.perf_counter()
            with h5py.File(path, "w") as f:
                f.create_dataset("image", data=images, chunks=(chunk_rows, *images.shape[1:]),
                                 **opts)
            t_write = time.perf_counter() - t0
            t0 = time.perf_counter()
            with h5py.File(path, "r") as f:
                back = f["image"][()]
            t_read = time.perf_counter() - t0
            assert np.array_equal(back, images)
            picks = rng.integers(0, n_chunks, 20)
            t0 = time.perf_counter()
            n_read = 0
            with h5py.File(path, "r", rdcc_nbytes=0) as f:
                ds = f["image"]
                for c in picks:
                    n_read += len(ds[c * chunk_rows:(c + 1) * chunk_rows])
            t_chunk = time.perf_counter() - t0
            out[f"{name}_ratio"] = raw / os.path.getsize(path)
            out[f"{name}_write_mb_s"] = raw / t_write / 1e6
            out[f"{name}_read_mb_s"] = raw / t_read / 1e6
            out[f"{name}_chunk_read_us_per_image"] = t_chunk / n_read * 1e6
        ref = np.repeat(rng.standard_normal((n_images // 100 + 1, 31, 8)).astype(np.float32),
                        100, axis=0)
        path = Path(tmp) / "ref.h5"
        with h5py.File(path, "w") as f:
            f.create_dataset("reference", data=ref, chunks=(chunk_rows, 31, 8), shuffle=True,
                             compression="lzf")
        out["reference_lzf_ratio"] = ref.nbytes / os.path.getsize(path)
    return out
