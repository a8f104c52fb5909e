"""The lens: OpenCV intrinsics and distortion, the rays of the sensor's pixels, the fold check.

Conventions are OpenCV's (and ROS ``sensor_msgs/CameraInfo``'s): pixel centres at integers,
(u, v) = (column, row); K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; a camera-frame point
(x, y, z) (OpenCV frame, z forward) has normalised coordinates (a, b) = (x / z, y / z) and
r = sqrt(a^2 + b^2).

Models (coefficient order exactly OpenCV's ``distCoeffs``):

* ``plumb_bob`` (k1, k2, p1, p2, k3) and ``rational_polynomial`` (k1, k2, p1, p2, k3, k4, k5,
  k6), radial-tangential: radial factor s(r) = (1 + k1 r^2 + k2 r^4 + k3 r^6) /
  (1 + k4 r^2 + k5 r^4 + k6 r^6), a_d = a s + 2 p1 a b + p2 (r^2 + 2 a^2),
  b_d = b s + p1 (r^2 + 2 b^2) + 2 p2 a b; u = fx a_d + cx, v = fy b_d + cy
  (``cv2.projectPoints``).
* ``equidistant`` (k1, k2, k3, k4), fisheye: theta = atan(r), theta_d = theta (1 + k1 theta^2 +
  k2 theta^4 + k3 theta^6 + k4 theta^8), (a_d, b_d) = (theta_d / r) (a, b)
  (``cv2.fisheye.projectPoints``).

The forward map (:meth:`Lens.distort`) is written vectorised in numpy because it is needed on
arbitrary arrays of rays and for the fold check (OpenCV's ``projectPoints`` takes 3-D points and
a pose); tests check it equals OpenCV's to 1e-9 px. The inverse (:meth:`Lens.undistort_pixels`)
is OpenCV's iterative ``undistortPoints`` (``cv2.fisheye.undistortPoints``), polished
by four Newton steps on the forward map (OpenCV's iteration stalls near 1e-4 px on strong
rational lenses).

OpenCV (``opencv-python-headless``) is imported inside the functions that need it: it is an
optional dependency of the package (the ``recon`` extra that every set-up installs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tubeaug.errors import require

#: distortion model -> number of coefficients (OpenCV's order)
MODELS: dict[str, int] = {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}

#: a fisheye ray must stay this far inside 90 degrees for a pinhole render to cover it
MAX_THETA_RAD = math.radians(85.0)

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float],
                tuple[float, float, float]]


def _criteria() -> tuple[int, int, float]:
    import cv2

    return (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)


@dataclass(frozen=True)
class Lens:
    """A sensor of ``width`` x ``height`` pixels behind a lens with OpenCV intrinsics/distortion.

    Attributes:
        width: image width [px] (CameraInfo ``image_width``).
        height: image height [px] (``image_height``).
        camera_matrix: K (3 x 3) [px], zero skew, last row (0, 0, 1).
        distortion_model: ``plumb_bob``, ``rational_polynomial`` or ``equidistant``.
        distortion_coefficients: OpenCV's coefficients of that model (5, 8 or 4 of them).

    Validation (before any work): finite K with fx, fy > 0, a known model with its number of
    coefficients, all finite, and a radial map that does not fold the image: r_d(r) (theta_d(theta)
    for the fisheye) strictly increasing from the centre out to the frame's corner radius, which
    it must reach (for the fisheye before theta = 85 deg, the widest ray a pinhole render covers).
    """

    width: int
    height: int
    camera_matrix: Matrix3
    distortion_model: str = "plumb_bob"
    distortion_coefficients: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            require(isinstance(value, (int, np.integer)) and not isinstance(value, bool)
                    and bool(0 < value <= 4096), f"image_{name}",
                    f"must be a whole number of pixels in [1, 4096], got {value!r}")
        k = np.asarray(self.camera_matrix, dtype=float)
        require(k.shape == (3, 3), "camera_matrix", f"must be 3 x 3, got shape {k.shape}")
        require(bool(np.all(np.isfinite(k))), "camera_matrix", "must be finite")
        require(bool(k[0, 0] > 0 and k[1, 1] > 0), "camera_matrix",
                f"fx and fy must be positive, got {k[0, 0]} and {k[1, 1]}")
        require(k[0, 1] == 0 and k[1, 0] == 0 and bool(np.array_equal(k[2], [0, 0, 1])),
                "camera_matrix", "must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew)")
        require(self.distortion_model in MODELS, "distortion_model",
                f"unknown model {self.distortion_model!r}; known: {', '.join(MODELS)}")
        d = np.asarray(self.distortion_coefficients, dtype=float)
        n = MODELS[self.distortion_model]
        require(d.shape == (n,), "distortion_coefficients",
                f"{self.distortion_model} takes {n} coefficients, got {d.size}")
        require(bool(np.all(np.isfinite(d))), "distortion_coefficients", "must be finite")
        self._check_unfolded()

    # -- geometry ------------------------------------------------------------------------------

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the field's name for the matrix
        """K (3, 3) as an array [px]."""
        return np.asarray(self.camera_matrix, dtype=float)

    @property
    def D(self) -> np.ndarray:  # noqa: N802
        """The distortion coefficients (n,) as an array (OpenCV's order)."""
        return np.asarray(self.distortion_coefficients, dtype=float)

    @property
    def fisheye(self) -> bool:
        """Whether the model is the equidistant fisheye."""
        return self.distortion_model == "equidistant"

    @property
    def distortion_free(self) -> bool:
        """Whether every coefficient is zero (a pinhole for the radial-tangential models)."""
        return not self.fisheye and not bool(np.any(self.D))

    def radial(self, r: np.ndarray) -> np.ndarray:
        """The radial map r -> r_d (..., ), normalised units; r = tan(theta) for the fisheye."""
        r = np.asarray(r, dtype=float)
        d = self.D
        if self.fisheye:
            t = np.arctan(r)
            t2 = t * t
            return t * (1 + t2 * (d[0] + t2 * (d[1] + t2 * (d[2] + t2 * d[3]))))
        return r * self._radial_factor(r * r)

    def _radial_factor(self, r2: np.ndarray) -> np.ndarray:
        d = self.D
        num = 1 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))
        if self.distortion_model == "rational_polynomial":
            return np.asarray(num / (1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7]))))
        return np.asarray(num)

    def distort(self, ab: np.ndarray) -> np.ndarray:
        """Normalised undistorted coordinates (..., 2) to distorted pixels (u, v) (..., 2)."""
        ab = np.asarray(ab, dtype=float)
        a, b = ab[..., 0], ab[..., 1]
        r2 = a * a + b * b
        d = self.D
        if self.fisheye:
            r = np.sqrt(r2)
            with np.errstate(divide="ignore", invalid="ignore"):
                scale = np.where(r > 0, self.radial(r) / r, 1.0)
            ad, bd = a * scale, b * scale
        else:
            s = self._radial_factor(r2)
            p1, p2 = d[2], d[3]
            ad = a * s + 2 * p1 * a * b + p2 * (r2 + 2 * a * a)
            bd = b * s + p1 * (r2 + 2 * b * b) + 2 * p2 * a * b
        k = self.K
        return np.stack([k[0, 0] * ad + k[0, 2], k[1, 1] * bd + k[1, 2]], axis=-1)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Camera-frame points (..., 3) with z > 0 [m] to distorted pixels (..., 2)."""
        p = np.asarray(points, dtype=float)
        return self.distort(p[..., :2] / p[..., 2:3])

    def undistort_pixels(self, uv: np.ndarray) -> np.ndarray:
        """Distorted pixels (..., 2) to normalised undistorted coordinates (..., 2) (OpenCV)."""
        import cv2

        uv = np.asarray(uv, dtype=np.float64)
        pts = uv.reshape(-1, 1, 2)
        if self.fisheye:
            out = cv2.fisheye.undistortPoints(pts, self.K, self.D, None, None, None, _criteria())
        else:
            out = cv2.undistortPoints(pts, self.K, self.D, None, None, None, _criteria())
        ab = np.asarray(out, dtype=float).reshape(uv.shape)
        return self._refine(ab, uv)

    def _refine(self, ab: np.ndarray, uv: np.ndarray, steps: int = 4) -> np.ndarray:
        """Newton steps on distort(ab) = uv (2 x 2 Jacobian by central differences): OpenCV's
        fixed-point iteration stalls at ~1e-4 px on strong rational lenses; this takes it to
        ~1e-10 px."""
        h = 1e-6
        ex, ey = np.array([h, 0.0]), np.array([0.0, h])
        for _ in range(steps):
            r = self.distort(ab) - uv
            jx = (self.distort(ab + ex) - self.distort(ab - ex)) / (2 * h)
            jy = (self.distort(ab + ey) - self.distort(ab - ey)) / (2 * h)
            det = jx[..., 0] * jy[..., 1] - jy[..., 0] * jx[..., 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                da = (jy[..., 1] * r[..., 0] - jy[..., 0] * r[..., 1]) / det
                db = (-jx[..., 1] * r[..., 0] + jx[..., 0] * r[..., 1]) / det
            step = np.stack([da, db], axis=-1)
            ab = np.where(np.isfinite(step), ab - step, ab)
        return ab

    def corner_radius(self) -> float:
        """The largest distorted normalised radius of the frame (its corners' pixel edges)."""
        k = self.K
        us = np.array([-0.5, self.width - 0.5])
        vs = np.array([-0.5, self.height - 0.5])
        a = (us - k[0, 2]) / k[0, 0]
        b = (vs - k[1, 2]) / k[1, 1]
        return float(np.sqrt(np.max(a * a) + np.max(b * b)))

    def _check_unfolded(self) -> None:
        """ConfigError unless r_d(r) increases strictly out to the frame's corner radius."""
        if self.distortion_free:
            return
        target = self.corner_radius()
        if self.fisheye:
            theta = np.linspace(0.0, MAX_THETA_RAD, 20001)
            r = np.tan(theta)
        else:
            r = np.linspace(0.0, 50.0, 50001)  # tan(88.9 deg)
        rd = self.radial(r)
        reach = np.nonzero(rd >= target)[0]
        stop = int(reach[0]) + 1 if reach.size else len(r)
        if self.distortion_model == "rational_polynomial":
            d, r2 = self.D, r[:stop] ** 2
            den = 1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7]))
            require(bool(np.all(den > 0)), "distortion_coefficients",
                    "the rational model's denominator vanishes inside the frame")
        steps = np.diff(rd[:stop])
        folds = np.nonzero(steps <= 0)[0]
        if folds.size:
            bad = r[folds[0]]
            raise_fold(self, f"the radial map r_d(r) stops increasing at r = {bad:.3g} "
                             f"(r_d = {rd[folds[0]]:.3g}) inside the frame, whose corners lie "
                             f"at r_d = {target:.3g}: the distortion folds the image")
        if not reach.size:
            what = "theta = 85 deg" if self.fisheye else "r = 50"
            raise_fold(self, f"the radial map never reaches the frame's corner radius "
                             f"r_d = {target:.3g} (maximum {rd.max():.3g} before {what}): the "
                             "frame sees beyond what the lens model covers")


def raise_fold(lens: Lens, reason: str) -> None:
    """The ConfigError of a folding distortion (one place for its field name)."""
    require(False, "distortion_coefficients", f"{lens.distortion_model}: {reason}")


def pinhole_matrix(fov_deg: float, width: int, height: int) -> Matrix3:
    """K of :class:`tubeaug.vision.camera.pinhole.CameraConfig` (square pixels, centred)."""
    f = 0.5 * width / math.tan(math.radians(fov_deg) / 2.0)
    return ((f, 0.0, (width - 1) / 2.0), (0.0, f, (height - 1) / 2.0), (0.0, 0.0, 1.0))


def ray_angle(ab: np.ndarray) -> np.ndarray:
    """Angle [rad] (...,) of the ray of normalised undistorted coordinates (..., 2) to the axis."""
    ab = np.asarray(ab, dtype=float)
    return np.asarray(np.arctan(np.hypot(ab[..., 0], ab[..., 1])))


def vignetting_gain(ab: np.ndarray, strength: float) -> np.ndarray:
    """Relative illumination cos(theta)^(4 strength) (...,) of rays (..., 2) (see sensor)."""
    if strength == 0:
        return np.ones(np.asarray(ab).shape[:-1])
    return np.asarray(np.cos(ray_angle(ab)) ** (4.0 * strength))
