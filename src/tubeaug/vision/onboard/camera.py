"""The vehicle's camera flying in a world: renders through a real camera, the policy's view.

:class:`OnboardCamera` joins a renderer of the camera model's wide ideal render camera
(:class:`~tubeaug.vision.camera.formation.RealCamera`), the image formation (motion blur from
sub-frame poses along the vehicle's own velocity, distortion, vignetting, the sensor, JPEG),
the per-episode state (auto-exposure, latency, noise stream:
:class:`~tubeaug.vision.camera.formation.CameraEpisodes`) and the policy's view of the raw
frame (:class:`~tubeaug.vision.camera.rectify.PolicyView`: undistortion, crop, resize).

It is an :class:`~tubeaug.vision.camera.pinhole.EpisodeImages`: a rollout starts it with its
episodes' seeds and calls the capture at every control step; the policy receives the view of
the frame captured ``latency`` before. :meth:`OnboardCamera.film` images one flight's states in
order for the reconstruction (raw frames, at their capture times: a frame's pose is the
estimator's at its time stamp, so no latency applies).

Sub-frame poses move the camera along the state's velocity during the exposure with the
attitude held (:func:`~tubeaug.vision.camera.formation.constant_velocity_states`): over a few
milliseconds the vehicle's rotation moves the image by well under a pixel (attitude rates of
the figure-eight are below 1 rad/s: < 0.1 px at 4 ms and 105 px/rad), its 3.5 m/s by several.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.formation import (
    CameraEpisodes,
    RealCamera,
    constant_velocity_states,
    subframe_offsets,
)
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig, ImageSource
from tubeaug.vision.camera.rectify import PolicyView
from tubeaug.vision.onboard.config import CameraModelConfig
from tubeaug.vision.render.base import ViewRenderer
from tubeaug.vision.render.pool import RendererPool
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.textures.unseen import fill_unseen
from tubeaug.vision.worlds.world import World, WorldConfig

#: seeds of the fresh cameras of direct calls (:meth:`OnboardCamera.__call__`), apart from any
#: episode seed of the project (collection and evaluation seeds are below 10^9)
DIRECT_SEED_BASE = 7_000_000_000
#: states imaged at once by a direct call (their wide renders and the fill's fields in memory)
DIRECT_CHUNK = 128


class OnboardCamera:
    """One camera model on B vehicles in the world that ``renderer`` draws.

    Args:
        renderer: a renderer of ``RealCamera(model).render_camera`` (ConfigError otherwise).
        model: the camera.
        policy: the policy's pinhole view of the frames.
        period_s: the control period [s] (frame interval; latency and exposure loop).
        subframes: sub-frame renders per frame (motion blur; 1: none).
    """

    def __init__(self, renderer: ViewRenderer, model: CameraModel, policy: CameraConfig,
                 period_s: float, subframes: int = 2) -> None:
        require(isinstance(subframes, int) and subframes >= 1, "camera.subframes",
                f"must be a whole number >= 1, got {subframes!r}")
        require(period_s > 0, "period_s", f"must be positive, got {period_s}")
        self.real = RealCamera(model)
        require(renderer.camera == self.real.render_camera, "renderer",
                "must render the camera model's render camera")
        self.renderer, self.model, self.policy = renderer, model, policy
        self.view = PolicyView(model.lens, policy)
        self.period_s, self.subframes = period_s, subframes
        self._direct_calls = 0

    def spec(self) -> dict[str, Any]:
        """What a policy trained on these images expects (stored in its files): the camera
        file's mapping and the policy's view of the frames."""
        p = self.policy
        return {"model": self.model.to_mapping(),
                "policy_view": {"fov_deg": p.fov_deg, "width": p.width, "height": p.height}}

    def _frames(self, x: np.ndarray, cams: CameraEpisodes, rows: np.ndarray,
                offsets: np.ndarray, fill: np.random.Generator | None = None) -> np.ndarray:
        n, s = offsets.shape
        sub = constant_velocity_states(x, offsets).reshape(n * s, 8)
        renders = self.renderer.render_states(sub)
        if fill is not None:  # random texture where the world has no surface, before the lens
            renders = fill_unseen(renders, fill)
        return cams.capture(renders.reshape(n, s, *renders.shape[1:]), rows)

    def start(self, seeds: Sequence[int]) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        """The capture of episodes with these seeds: (states (n, 8), rows (n,)) -> the policy's
        images (n, h, w) uint8 of the frames captured the latency before."""
        cams = CameraEpisodes(self.real, seeds, self.period_s)

        def capture(x: np.ndarray, rows: np.ndarray) -> np.ndarray:
            x = np.asarray(x, dtype=float)
            rows = np.asarray(rows, dtype=int)
            offsets = cams.time_offsets(self.subframes, rows)
            return self.view(self._frames(x, cams, rows, offsets))

        return capture

    def __call__(self, x: np.ndarray, fill: np.random.Generator | None = None) -> np.ndarray:
        """The policy's images (B, h, w) of independent states (B, 8) (e.g. tube samples):
        each from a fresh camera (initial exposure, no past frame, no latency: a state without
        a past), its noise from its own seed (calls numbered in order, so the same sequence of
        calls gives the same images). ``fill``: put random texture where the world has no
        surface (:func:`~tubeaug.vision.textures.unseen.fill_unseen`, drawn from this
        Generator) in the renders, before the lens and the sensor."""
        x = np.asarray(x, dtype=float)
        require(x.ndim == 2 and x.shape[1] == 8, "states", f"must have shape (B, 8), got {x.shape}")
        first = DIRECT_SEED_BASE + self._direct_calls
        self._direct_calls += len(x)
        p = self.policy
        out = np.empty((len(x), p.height, p.width), np.uint8)
        for start in range(0, len(x), DIRECT_CHUNK):  # bounded memory: renders are wide
            part = x[start:start + DIRECT_CHUNK]
            cams = CameraEpisodes(self.real, range(first + start, first + start + len(part)),
                                  self.period_s, latency=False)
            offsets = subframe_offsets(cams.exposure.exposure_s, self.subframes)
            out[start:start + len(part)] = self.view(
                self._frames(part, cams, np.arange(len(part)), offsets, fill))
        return out

    def film(self, x: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Raw frames (T, H, W) uint8 of one flight's states (T, 8), one per control step in
        order, each at its own time stamp (the exposure's middle), the episode's noise stream
        and auto-exposure as in flight; and each frame's exposure time x analogue gain (T,)
        [s], the metadata a camera driver stamps on its frames."""
        x = np.asarray(x, dtype=float)
        require(x.ndim == 2 and x.shape[1] == 8, "states", f"must have shape (T, 8), got {x.shape}")
        cams = CameraEpisodes(self.real, [seed], self.period_s, latency=False)
        row = np.zeros(1, dtype=int)
        lens = self.model.lens
        out = np.empty((len(x), lens.height, lens.width), np.uint8)
        exposure = np.empty(len(x))
        for t in range(len(x)):
            exposure[t] = cams.exposure.exposure_s[0] * cams.exposure.gain[0]
            offsets = subframe_offsets(cams.exposure.exposure_s, self.subframes)
            out[t] = self._frames(x[t:t + 1], cams, row, offsets)[0]
        return out, exposure


class CameraSession:
    """What a job flies with: the vehicle's camera in a world, as an image source to pass to
    rollouts (``source``), and the renderer behind it (closed by :meth:`close`).

    With the ideal camera (``CameraModelConfig(file=None)``) ``source`` is the renderer's own
    ``render_states`` of the policy's pinhole, the project's earlier images bit for bit.
    """

    def __init__(self, world: World | WorldConfig, camera: CameraModelConfig | CameraModel,
                 policy: CameraConfig, period_s: float, workers: int = 1,
                 subframes: int = 2) -> None:
        """``camera``: the configuration (its file and sub-frames) or a camera model itself
        (flown with ``subframes``)."""
        self.onboard: OnboardCamera | None = None
        if isinstance(camera, CameraModelConfig):
            if camera.ideal:
                self.renderer = _renderer(world, policy, workers)
                self.source: ImageSource = self.renderer.render_states
                return
            model, subframes = camera.load(), camera.subframes
        else:
            model = camera
        render_camera = RealCamera(model).render_camera
        self.renderer = _renderer(world, render_camera, workers)
        self.onboard = OnboardCamera(self.renderer, model, policy, period_s, subframes)
        self.source = self.onboard

    def close(self) -> None:
        """Release the renderer(s)."""
        self.renderer.close()

    def __enter__(self) -> CameraSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _renderer(world: World | WorldConfig, camera: CameraConfig, workers: int
              ) -> Renderer | RendererPool:
    if workers > 1:
        return RendererPool(world, camera, workers=workers)
    return Renderer(world, camera)
