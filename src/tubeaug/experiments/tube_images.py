"""Where the tube samples' images come from: one tagged type for the main job
(:class:`~tubeaug.experiments.learn.LearnConfig`) and the study's conditions
(:class:`~tubeaug.experiments.study.Condition`).

``kind`` picks the source, and only the fields that kind needs may be set:

- ``true``: the deployment world itself (no fields);
- ``mesh``: another world, ``world`` (typically a mesh file: ``world: {source: room.ply}``);
- ``reconstruction``: the mesh reconstructed from the run's own demonstration (learn: made first,
  into ``out/reconstruction``; the study: each seed's, made once), its images from the GL
  renderer of its baked texture (``views: baked``) or from the demonstration's own frames warped
  through its depth (``views: frames``, image-based rendering);
- ``degraded``: the true room degraded one way, ``degrade``
  (:class:`~tubeaug.vision.worlds.world.Degradation`).

The demonstrations and every evaluation still fly in the deployment world. :func:`from_old_keys`
converts the keys configurations and records carried before this type (learn's
``augment_world`` / ``reconstruct`` / ``augment_views``; a condition's ``augment`` / ``degrade`` /
``augment_views``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from tubeaug.errors import ConfigError, require
from tubeaug.vision.camera.pinhole import CameraConfig, ImageSource
from tubeaug.vision.onboard.camera import CameraSession
from tubeaug.vision.onboard.config import CameraModelConfig
from tubeaug.vision.render.base import ViewRenderer
from tubeaug.vision.worlds.world import Degradation, WorldConfig

TubeImageKind = Literal["true", "mesh", "reconstruction", "degraded"]
KINDS: tuple[str, ...] = ("true", "mesh", "reconstruction", "degraded")
VIEWS: tuple[str, ...] = ("baked", "frames")


@dataclass(frozen=True)
class TubeImages:
    """Where the tube samples' images come from (see the module docstring).

    Attributes:
        kind: "true", "mesh", "reconstruction" or "degraded".
        world: with ``kind = "mesh"``: the world to render from (required then, else unset).
        views: with ``kind = "reconstruction"``: "baked" (its texture) or "frames" (the
            demonstration's frames); "baked" otherwise.
        degrade: with ``kind = "degraded"``: the degradation of the true room (required then,
            else unset).
        camera: how the samples are imaged in an augmentation world (mesh, reconstruction or
            degraded room, baked views) when the vehicle carries a real camera: ``vehicle``
            through its own camera model, as in flight (:func:`augmentation_camera`), or
            ``pinhole``: ideal renders of the policy's view (the calibrated look of
            ``run.camera_look`` laid on them when set). With the ideal camera both are the
            same images; kind ``true`` images through the deployment camera itself.
    """

    kind: TubeImageKind = "true"
    world: WorldConfig | None = None
    views: Literal["baked", "frames"] = "baked"
    degrade: Degradation | None = None
    camera: Literal["vehicle", "pinhole"] = "vehicle"

    def __post_init__(self) -> None:
        require(self.kind in KINDS, "tube_images.kind",
                f"must be one of {', '.join(KINDS)}, got {self.kind!r}")
        require(self.views in VIEWS, "tube_images.views",
                f"must be one of {', '.join(VIEWS)}, got {self.views!r}")
        require((self.world is not None) == (self.kind == "mesh"), "tube_images.world",
                "is needed with kind mesh, and only then")
        require((self.degrade is not None) == (self.kind == "degraded"), "tube_images.degrade",
                "is needed with kind degraded, and only then")
        require(self.camera in ("vehicle", "pinhole"), "tube_images.camera",
                f"must be vehicle or pinhole, got {self.camera!r}")
        require(self.camera == "vehicle" or self.kind != "true", "tube_images.camera",
                "kind true images the tube samples through the deployment camera itself")
        require(self.views == "baked" or self.kind == "reconstruction", "tube_images.views",
                "'frames' renders from the demonstration's own frames, which only kind "
                "reconstruction provides")

    @property
    def from_reconstruction(self) -> bool:
        """Whether the images need the run's reconstruction."""
        return self.kind == "reconstruction"

    def augment_world(self, true_world: WorldConfig, mesh: str | None) -> WorldConfig | None:
        """The world the tube samples are rendered from, None for the deployment world itself.

        Args:
            true_world: the deployment world (the true room) a degradation applies to.
            mesh: the reconstruction's mesh file (needed for kind reconstruction).
        """
        if self.kind == "mesh":
            return self.world
        if self.kind == "degraded":
            return dataclasses.replace(true_world, degrade=self.degrade)
        if self.kind == "reconstruction":
            if mesh is None:
                raise ConfigError("tube_images", "kind reconstruction needs the run's "
                                                 "reconstruction")
            return WorldConfig(source=mesh)
        return None


def from_old_keys(data: Mapping[str, Any], world_key: str, where: str) -> dict[str, Any]:
    """The ``tube_images`` mapping for the keys written before :class:`TubeImages`.

    Args:
        data: the old keys present: learn's ``augment_world`` (a world mapping or null),
            ``reconstruct`` (a setup mapping: reconstruct; null: don't) and ``augment_views``
            ("mesh" or "frames"), or a condition's ``augment`` ("true", "reconstruction",
            "degraded"), ``degrade`` and ``augment_views``.
        world_key: "augment_world" (learn) or "augment" (a condition).
        where: for errors.

    Returns:
        ``{"kind": ..., ...}`` (the old "mesh" views are now called "baked").

    Raises:
        ConfigError: old keys that contradict each other.
    """
    views = data.get("augment_views") or "mesh"
    if views not in ("mesh", "frames"):
        raise ConfigError(f"{where}.augment_views", f"must be 'mesh' or 'frames', got {views!r}")
    if world_key == "augment":
        kind = data.get("augment") or "true"
        out: dict[str, Any] = {"kind": kind}
        if data.get("degrade") is not None:
            out["degrade"] = data["degrade"]
    else:
        world, reconstruct = data.get("augment_world"), data.get("reconstruct")
        require(world is None or reconstruct is None, f"{where}.augment_world",
                "give an augmentation world or reconstruct one, not both")
        out = ({"kind": "mesh", "world": world} if world is not None
               else {"kind": "reconstruction"} if reconstruct is not None else {"kind": "true"})
    if views == "frames":
        out["views"] = "frames"
    return out


def augmentation_camera(world: WorldConfig, images: TubeImages,
                        camera_model: CameraModelConfig, policy: CameraConfig, period_s: float,
                        workers: int = 1) -> CameraSession:
    """The camera the tube samples are seen through in an augmentation world (a mesh, the
    reconstruction) by ``images.camera``: the vehicle's own camera model, as in flight (each
    sample from a fresh camera: its initial exposure, no latency), or the policy's ideal
    pinhole (on whose renders the rounds lay ``run.camera_look``, if set:
    :func:`tubeaug.experiments.rounds.run_method`). With the ideal camera both are the
    pinhole's renderer, the earlier images bit for bit."""
    pinhole = images.camera == "pinhole"
    return CameraSession(world, CameraModelConfig() if pinhole else camera_model, policy,
                         period_s, workers)


def image_source(renderer: ViewRenderer | CameraSession) -> ImageSource:
    """What rollouts and tube samples call: a session's source or a renderer's states view."""
    return renderer.source if isinstance(renderer, CameraSession) else renderer.render_states
