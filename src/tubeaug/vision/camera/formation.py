"""Image formation of a :class:`~tubeaug.vision.camera.model.CameraModel` from ideal renders.

The renderer draws ideal pinhole images. A real camera's frame is made from them in this order:

1. :attr:`RealCamera.render_camera`: an ideal pinhole (square pixels, centred) wide enough that
   the undistorted ray of every sensor pixel (plus one pixel of margin for bilinear sampling)
   falls inside it, with focal length ``render_oversample`` x max(fx, fy). The caller renders it
   (any ``ViewRenderer`` built with that camera).
2. Motion blur: the caller renders S sub-frame poses spread over the exposure
   (:func:`subframe_offsets`, :func:`constant_velocity_states`); the S renders of a frame are
   averaged in linear radiance (the unlit render's grey is linear), the exposure's integral.
   Defocus (``sensor.defocus_px``): a Gaussian blur of that optical image.
3. Distortion: ``cv2.remap`` of the averaged render through maps built once per camera (for
   each sensor pixel, its ray's position in the render, from ``cv2.undistortPoints``), bilinear.
4. Vignetting: the gain map cos(theta)^(4 s) of each pixel's ray, built once.
5. The sensor (:func:`tubeaug.vision.camera.sensor.read_out`): electrons, shot and read noise,
   full well, gain, ADC, response curve; then optional JPEG.

With the identity camera (:meth:`CameraModel.ideal`) steps 3 and 4 are skipped and the render
camera is the ideal camera itself, so frames equal the renders bit for bit. Randomness comes
only from the numpy Generator passed in: the same seed gives the same frames.

:class:`CameraEpisodes` keeps the per-episode state of B cameras flying at once: the
auto-exposure loop, the latency FIFO and one Generator per episode, from its seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.exposure import AutoExposure
from tubeaug.vision.camera.latency import FrameDelay, delay_steps, latency_remainder
from tubeaug.vision.camera.lens import pinhole_matrix, vignetting_gain
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.camera.sensor import FrameReadOut, jpeg_roundtrip


def _pixel_grid(width: int, height: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    return np.stack([u, v], axis=-1)


def _border(width: int, height: int) -> np.ndarray:
    """Pixel-edge points around a width x height frame, one pixel outside it (..., 2)."""
    us = np.linspace(-1.5, width + 0.5, 4 * width + 9)
    vs = np.linspace(-1.5, height + 0.5, 4 * height + 9)
    return np.concatenate([np.stack([us, np.full_like(us, v)], -1) for v in (vs[0], vs[-1])]
                          + [np.stack([np.full_like(vs, u), vs], -1) for u in (us[0], us[-1])])


class RealCamera:
    """The maps and tables of one camera, built once; :meth:`expose` makes its frames."""

    def __init__(self, model: CameraModel) -> None:
        import cv2

        self.model = model
        lens, sensor = model.lens, model.sensor
        self.lut = sensor.response_lut()
        k = lens.K
        identity = (lens.distortion_free and model.render_oversample == 1.0
                    and k[0, 0] == k[1, 1] and k[0, 2] == (lens.width - 1) / 2
                    and k[1, 2] == (lens.height - 1) / 2)
        if identity:
            fov = round(math.degrees(2 * math.atan(0.5 * lens.width / k[0, 0])), 9)
            self.render_camera = CameraConfig(fov, lens.width, lens.height, model.near,
                                              model.far, model.T_BC)
            # the ideal camera's own K (equal to lens.K up to rounding of the angle)
            same = np.allclose(pinhole_matrix(fov, lens.width, lens.height), k, rtol=1e-12)
            identity = bool(same)
        if identity:
            self.map1 = self.map2 = None
            rays = lens.undistort_pixels(_pixel_grid(lens.width, lens.height))
        else:
            edge = lens.undistort_pixels(_border(lens.width, lens.height))
            f = model.render_oversample * max(k[0, 0], k[1, 1])
            half_w = math.ceil(f * float(np.max(np.abs(edge[:, 0]))) + 1.0)
            half_h = math.ceil(f * float(np.max(np.abs(edge[:, 1]))) + 1.0)
            require(2 * max(half_w, half_h) <= 4096, "camera_matrix",
                    f"the lens's field of view needs an ideal render of {2 * half_w} x "
                    f"{2 * half_h} px (at most 4096): lower render_oversample or the field "
                    "of view")
            w, h = 2 * half_w, 2 * half_h
            fov = math.degrees(2 * math.atan(0.5 * w / f))
            self.render_camera = CameraConfig(fov, w, h, model.near, model.far, model.T_BC)
            fr = self.render_camera.focal_px
            cx, cy = self.render_camera.principal_point
            rays = lens.undistort_pixels(_pixel_grid(lens.width, lens.height))
            mx = (fr * rays[..., 0] + cx).astype(np.float32)
            my = (fr * rays[..., 1] + cy).astype(np.float32)
            # the 1/32-px fixed-point positions of CV_16SC2, stored back as float maps: the same
            # bilinear result bit for bit, but remap's float-map path is ~3.5x faster
            self.map1, self.map2 = cv2.convertMaps(*cv2.convertMaps(mx, my, cv2.CV_16SC2),
                                                   cv2.CV_32FC1)
        self.rays = rays
        self.gain_map = (None if sensor.vignetting == 0 else
                         vignetting_gain(rays, sensor.vignetting).astype(np.float32))

    def distort(self, radiance: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Renders (B, Hr, Wr) float32 of the render camera on the sensor's grid (B, H, W)
        (into ``out`` if given), or one render (Hr, Wr) to (H, W)."""
        import cv2

        if self.map1 is None:
            if out is None:
                return radiance
            np.copyto(out, radiance)
            return out
        lens = self.model.lens
        if radiance.ndim == 2:
            if out is None:
                out = np.empty((lens.height, lens.width), np.float32)
            cv2.remap(radiance, self.map1, self.map2, cv2.INTER_LINEAR, dst=out,
                      borderMode=cv2.BORDER_REPLICATE)
            return out
        if out is None:
            out = np.empty((len(radiance), lens.height, lens.width), np.float32)
        for i, img in enumerate(radiance):
            self.distort(img, out[i])
        return out

    def expose(self, renders: np.ndarray,
               rng: np.random.Generator | Sequence[np.random.Generator] | None,
               exposure_s: np.ndarray | None = None, gain: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Frames of B exposures from their sub-frame renders.

        Args:
            renders: (B, S, Hr, Wr) uint8 renders of the render camera at S sub-frame poses
                during each exposure (S = 1: no motion blur), or (B, Hr, Wr).
            rng: the noise's Generator, or one per frame (B; each frame's noise then depends
                on its own Generator only), None only for a noise-free sensor.
            exposure_s: (B,) exposure times [s] (default: the sensor's).
            gain: (B,) analogue gains (default: the sensor's).

        Returns:
            frames (B, H, W) uint8 and their mean linear signal (B,) (fraction of full scale).
        """
        import cv2

        renders = np.asarray(renders)
        if renders.ndim == 3:
            renders = renders[:, None]
        cam = self.render_camera
        require(renders.ndim == 4 and renders.shape[2:] == (cam.height, cam.width), "renders",
                f"must have shape (B, S, {cam.height}, {cam.width}), got {renders.shape}")
        b, s = renders.shape[:2]
        sensor, lens = self.model.sensor, self.model.lens
        rngs = (list(rng) if isinstance(rng, Sequence) else [rng] * b)
        require(len(rngs) == b, "rng", f"one Generator per frame: got {len(rngs)} for {b}")
        t = np.full(b, sensor.exposure_s) if exposure_s is None else np.asarray(exposure_s)
        g = np.full(b, sensor.analog_gain) if gain is None else np.asarray(gain)
        t = np.asarray(t, dtype=np.float64).reshape(b)
        g = np.asarray(g, dtype=np.float64).reshape(b)
        # frame by frame through one set of buffers (they stay in the cache)
        readout = FrameReadOut(sensor, self.gain_map, self.lut, (lens.height, lens.width))
        average = np.empty((cam.height, cam.width), np.float32)
        on_grid = (average if self.map1 is None
                   else np.empty((lens.height, lens.width), np.float32))
        frames = np.empty((b, lens.height, lens.width), self.lut.dtype)
        mean = np.empty(b)
        total = (np.empty((cam.height, cam.width), np.uint16)
                 if 1 < s <= 257 and renders.dtype == np.uint8 else None)
        # defocus sigma in render pixels (the render samples the centre render_oversample x
        # finer than the sensor)
        defocus = sensor.defocus_px * self.model.render_oversample
        threads = cv2.getNumThreads()
        # one thread: the remap reads the render this thread just converted, from its own cache
        # (two threads: 1.5x slower per frame here)
        cv2.setNumThreads(1)
        try:
            for i in range(b):
                if s == 1:
                    np.copyto(average, renders[i, 0])
                else:  # the sub-frames' mean in linear radiance (sums of whole numbers: exact)
                    if total is None:
                        np.add.reduce(renders[i], axis=0, dtype=np.float32, out=average)
                    else:  # integer adds, 2x faster than summing in float32
                        np.add.reduce(renders[i], axis=0, dtype=np.uint16, out=total)
                        np.copyto(average, total)
                    average *= np.float32(1.0 / s)
                if defocus > 0:  # the optical image's blur, before the sensor samples it
                    cv2.GaussianBlur(average, (0, 0), defocus, dst=average,
                                     borderType=cv2.BORDER_REPLICATE)
                if self.map1 is not None:
                    self.distort(average, on_grid)
                mean[i] = readout(on_grid, float(t[i]), float(g[i]), rngs[i], frames[i])
        finally:
            cv2.setNumThreads(threads)
        mean /= lens.height * lens.width  # as numpy.mean of the DN, then the full scale
        mean /= sensor.dn_max
        if sensor.jpeg_quality is not None:
            frames = jpeg_roundtrip(frames, sensor.jpeg_quality)
        return frames, mean


def subframe_offsets(exposure_s: np.ndarray, n: int) -> np.ndarray:
    """Times (B, n) [s] of n sub-frames relative to the frame's time stamp, which is the middle
    of the exposure: the midpoints of n equal parts of [-t_e / 2, t_e / 2]."""
    require(n >= 1, "subframes", f"must be >= 1, got {n}")
    t = np.asarray(exposure_s, dtype=float).reshape(-1, 1)
    return t * ((np.arange(n) + 0.5) / n - 0.5)


def constant_velocity_states(x: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Linear states (B, n, 8) at ``offsets`` (B, n) [s] from x (B, 8) [p, v, roll, pitch]:
    positions moved along the velocity, attitude held (a few milliseconds of flight)."""
    x = np.asarray(x, dtype=float)
    out = np.repeat(x[:, None, :], offsets.shape[1], axis=1)
    out[..., 0:3] += offsets[..., None] * x[:, None, 3:6]
    return out


#: the camera's random stream of an episode (:func:`camera_rng`), apart from the flight's own
STREAM_CAMERA = 3


def camera_rng(seed: int) -> np.random.Generator:
    """The Generator of the camera noise of the episode with this seed (the flight's streams,
    ``tubeaug.sim.flight.episode_rng``, are 0-2 of the same seed sequence)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), STREAM_CAMERA]))


class CameraEpisodes:
    """B cameras flying at once: auto-exposure state, latency FIFO and noise, per episode.

    A runner calls :meth:`capture` once per control step with the renders of that step's
    sub-frame poses of the episodes still flying (``rows``); it returns the frames the policy
    acts on (delayed by the latency's whole steps) and updates each episode's exposure for its
    next frame. :meth:`time_offsets` gives the sub-frame times to render: spread over the
    exposure and shifted back by the latency's remainder below one step, so that the latency
    is exact at any control period. Each episode's noise comes from its own seed's Generator
    (:func:`camera_rng`): an episode's frames do not depend on which episodes fly beside it.
    """

    def __init__(self, camera: RealCamera, seeds: Sequence[int], period_s: float,
                 latency: bool = True) -> None:
        """Episodes with these ``seeds`` at control period ``period_s`` [s]; ``latency``
        False: frames at their own capture time, undelayed (a flight filmed for its images)."""
        sensor = camera.model.sensor
        self.camera = camera
        self.period_s = period_s
        self.rngs = [camera_rng(s) for s in seeds]
        n = len(self.rngs)
        self.exposure = AutoExposure(sensor.auto_exposure, sensor.exposure_s,
                                     sensor.analog_gain, n, sensor.dn_max)
        latency_s = sensor.latency_s if latency else 0.0
        steps = delay_steps(latency_s, period_s)
        self.remainder_s = latency_remainder(latency_s, period_s)
        self.delay = FrameDelay(steps, n)

    def time_offsets(self, subframes: int, rows: np.ndarray | None = None) -> np.ndarray:
        """(n, subframes) times [s], relative to the step, of the sub-frames to render for the
        episodes ``rows`` (default all): the exposure's spread minus the latency's remainder."""
        t = self.exposure.exposure_s if rows is None else self.exposure.exposure_s[rows]
        return subframe_offsets(t, subframes) - self.remainder_s

    def capture(self, renders: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Frames (n, H, W) for the policy from this step's renders (n, S, Hr, Wr) of the
        episodes ``rows`` (default all)."""
        idx = np.arange(len(self.rngs)) if rows is None else np.asarray(rows, dtype=int)
        frames, mean = self.camera.expose(renders, [self.rngs[i] for i in idx],
                                          self.exposure.exposure_s[idx], self.exposure.gain[idx])
        self.exposure.update(mean, self.period_s, idx)
        return self.delay.push(frames, idx)
