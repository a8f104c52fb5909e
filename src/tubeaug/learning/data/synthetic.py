"""Synthetic records with known structure, for tests and benchmarks of the learning code.

Nothing here is physics: :func:`regression_samples` makes inputs whose label is a known function
of them (the image's bright spot encodes two numbers the network must read out), so a learning
test can assert that training recovers it; :func:`fake_demonstration` makes a well-formed
:class:`Demonstration` of any length for storage and throughput tests.
"""

from __future__ import annotations

import numpy as np

from tubeaug.dynamics.state import NU, NX
from tubeaug.learning.data.records import N_OTHER, AugmentedSamples, Demonstration


def spot_images(centres: np.ndarray, size: int, width: float = 0.12) -> np.ndarray:
    """uint8 images (M, 1, size, size): a Gaussian bright spot at ``centres`` (M, 2) in [0, 1]^2
    (column, row), on a grey background."""
    grid = (np.arange(size) + 0.5) / size
    dx = grid[None, None, :] - centres[:, 0, None, None]
    dy = grid[None, :, None] - centres[:, 1, None, None]
    img = 40.0 + 200.0 * np.exp(-(dx**2 + dy**2) / (2 * width**2))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)[:, None]


def regression_samples(n: int, seed: int, image_size: int = 16, window: int = 31,
                       images: bool = True, offset: float = 0.0) -> AugmentedSamples:
    """n samples whose label u and target x_target are fixed functions of the inputs.

    u = [0.6 c_x - 0.3 + 0.3 o_0 + offset, 0.5 c_y - 0.25 - 0.2 r_{0,6}, 1.5 o_3 + 0.5 r_{N,2}]
    with (c_x, c_y) the spot's centre in the image (or, without images, x_target's first two
    components), o = other, r = reference. ``offset`` shifts the first label (a "new task").
    """
    rng = np.random.default_rng(seed)
    centre = rng.uniform(0.2, 0.8, size=(n, 2))
    other = 0.3 * rng.standard_normal((n, N_OTHER))
    reference = rng.standard_normal((n, window, NX))
    u = np.stack([
        0.6 * centre[:, 0] - 0.3 + 0.3 * other[:, 0] + offset,
        0.5 * centre[:, 1] - 0.25 - 0.2 * reference[:, 0, 6],
        1.5 * other[:, 3] + 0.5 * reference[:, -1, 2],
    ], axis=1)
    x_target = np.concatenate([4.0 * centre - 2.0, np.full((n, 1), 1.5), other], axis=1)
    return AugmentedSamples(
        other=other, reference=reference, u=u, x_target=x_target, source_step=np.arange(n),
        image=spot_images(centre, image_size) if images else None, seed=seed,
    )


def fake_demonstration(steps: int, seed: int, image_size: int = 64, window: int = 31,
                       images: bool = True, domain: str = "noise") -> Demonstration:
    """A well-formed demonstration with smooth random states (no physics)."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(0.05 * rng.standard_normal((steps, NX)), axis=0)
    reference = x[:, None, :] + 0.1 * rng.standard_normal((steps, window, NX))
    x_bar = x + 0.01 * rng.standard_normal((steps, NX))
    u_bar = 0.1 * rng.standard_normal((steps, NU))
    u = u_bar + 0.05 * rng.standard_normal((steps, NU))
    centre = 0.5 + 0.3 * np.tanh(x[:, :2])
    return Demonstration(
        other=x[:, 3:] + 0.03 * rng.standard_normal((steps, N_OTHER)), reference=reference, u=u,
        x_hat=x + 0.02 * rng.standard_normal((steps, NX)), x_bar=x_bar, u_bar=u_bar, x=x,
        timing_ms=rng.uniform(0.05, 0.2, steps), seed=seed, domain=domain,
        image=spot_images(centre, image_size) if images else None,
    )


def fake_samples(demo: Demonstration, per_step: int, seed: int) -> AugmentedSamples:
    """per_step perturbed copies of every step of ``demo`` (images repeated, no rendering)."""
    rng = np.random.default_rng(seed)
    step = np.repeat(np.arange(len(demo)), per_step)
    x = demo.x_bar[step] + 0.1 * rng.uniform(-1, 1, (len(step), NX))
    u = demo.u_bar[step] + 0.1 * (x - demo.x_bar[step])[:, :NU]
    return AugmentedSamples(
        other=x[:, 3:], reference=demo.reference[step], u=u,
        x_target=x, source_step=step, image=None if demo.image is None else demo.image[step],
        seed=seed,
    )
