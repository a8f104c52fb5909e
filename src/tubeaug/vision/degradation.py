"""A mesh imperfection as configuration: which degradations, how strong, which seed.

:attr:`tubeaug.vision.world.WorldConfig.degrade` holds one; the world loader applies it
(:func:`tubeaug.vision.degrade.apply_degradation`) after placing the mesh, so a degraded room
is declared in a preset like any world. The functions and their measured effects are in
:mod:`tubeaug.vision.degrade`.
"""

from __future__ import annotations

from dataclasses import dataclass

from tubeaug.errors import require

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Degradation:
    """Degradations, applied in this order (each off at its default).

    Attributes:
        max_edge_m: subdivide to edges of at most this before holes and vertex noise [m]; a
            coarse room (12 triangles) must be subdivided for local degradations, and the
            renderer's cost grows with the triangle count.
        holes: fraction of the surface area removed, in round patches.
        hole_radius_m: radius of the patches [m].
        vertex_noise_m: Gaussian vertex displacement, standard deviation [m].
        blur_m: Gaussian texture blur, sigma on the surface [m].
        texture_factor: textures with this many times fewer texels per side (1: unchanged).
        translation_m: misalignment of the whole mesh [m].
        rotation_deg: misalignment rotation, ZYX Euler [deg] about the world origin.
        scale_error: relative scale error of the whole mesh (0.05: 5 % too large).
        seed: seed of the random degradations.
    """

    max_edge_m: float = 0.25
    holes: float = 0.0
    hole_radius_m: float = 0.5
    vertex_noise_m: float = 0.0
    blur_m: float = 0.0
    texture_factor: float = 1.0
    translation_m: Vec3 = (0.0, 0.0, 0.0)
    rotation_deg: Vec3 = (0.0, 0.0, 0.0)
    scale_error: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        require(self.max_edge_m > 0, "degrade.max_edge_m", "must be positive")
        require(0 <= self.holes < 1, "degrade.holes", f"must lie in [0, 1), got {self.holes}")
        require(self.hole_radius_m > 0, "degrade.hole_radius_m", "must be positive")
        require(self.vertex_noise_m >= 0, "degrade.vertex_noise_m", "must be >= 0")
        require(self.blur_m >= 0, "degrade.blur_m", "must be >= 0")
        require(self.texture_factor >= 1, "degrade.texture_factor", "must be >= 1")
        require(len(self.translation_m) == 3 and len(self.rotation_deg) == 3,
                "degrade.translation_m", "translation and rotation need three values each")
        require(self.scale_error > -1, "degrade.scale_error", "must be > -1")

    @property
    def local(self) -> bool:
        """Whether a degradation needs a subdivided mesh (holes, vertex noise)."""
        return self.holes > 0 or self.vertex_noise_m > 0
