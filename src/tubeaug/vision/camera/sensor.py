"""The image sensor: scene radiance to electrons to digital numbers to 8-bit grey (EMVA 1288).

The renderer is unlit: a render's grey level x in [0, 255] is the scene's relative radiance,
255 being a surface that sends ``white_rate_e_per_s`` electrons per second into a pixel on the
optical axis. For a pixel with relative illumination V (vignetting, :mod:`lens`), exposure time
t_e [s] and analogue gain g (EMVA 1288's linear model, photons already converted with the quantum
efficiency folded into ``white_rate_e_per_s``):

    mu_e   = (x / 255) V white_rate t_e + dark_current t_e                  [e-]
    e      = min(mu_e + shot + read, full_well)                             [e-]
    DN     = clip(rint(g (2^bits - 1) / full_well  e), 0, 2^bits - 1)       [DN]
    grey   = rint(255 f(DN / (2^bits - 1)))                                 [uint8]

shot noise has variance mu_e (``shot_noise``: ``gaussian``, the normal approximation EMVA 1288
itself uses, one draw per pixel together with the read noise; ``poisson``, exact Poisson counts
plus a Gaussian read noise; ``none``), read noise is Gaussian with ``read_noise_e`` [e- rms].
At gain 1 the full well maps to the ADC's full scale (system gain K = g (2^bits - 1) /
full_well [DN/e-]), so the DN variance is K^2 (mu_e + read_noise_e^2) + 1/12 below saturation.
f is the response curve: y = x^(1 / response_gamma) (an encoding gamma; 1 linear) or, when
``response_table`` is given, the piecewise-linear curve through (i / (n - 1), table[i]). The
response and the 8-bit conversion are one lookup table of 2^bits entries, built once.

The normal draws come from :func:`standard_normal` (Box-Muller in float32 on the Generator's bit
generator, one call per frame); :func:`read_out` works frame by frame on one set of buffers
(:class:`FrameReadOut`), in place.

Identity settings (:meth:`SensorConfig.ideal`): white_rate t_e = full_well, gain 1, 8 bits, no
noise, dark current 0, linear response, no vignetting, no JPEG: grey = x bit for bit.

Optional JPEG (``jpeg_quality``): each frame encoded and decoded by ``cv2.imencode`` at that
quality (what a camera streaming MJPEG delivers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from tubeaug.errors import require

SHOT_NOISE = ("gaussian", "poisson", "none")


def _finite_nonneg(value: float, name: str, positive: bool = False) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    require(ok and (value > 0 if positive else value >= 0), f"sensor.{name}",
            f"must be a finite {'positive' if positive else 'non-negative'} number, got "
            f"{value!r}" + (" (YAML reads 1.5e6 as text: write 1.5e+6 or 1500000.0)"
                            if isinstance(value, str) else ""))


@dataclass(frozen=True)
class AutoExposureConfig:
    """Auto-exposure: a first-order loop on the frame's mean linear signal.

    Attributes:
        enabled: whether exposure and gain follow the loop (else they stay at the sensor's).
        target_mean: the mean linear signal aimed at, a fraction of the ADC's full scale in
            (0, 1) (measured before the response curve, as ISP statistics are).
        time_constant_s: first-order time constant tau [s] of log(exposure x gain).
        exposure_min_s: shortest exposure [s].
        exposure_max_s: longest exposure [s] (beyond it the gain rises).
        gain_min: smallest analogue gain (>= 1 in practice).
        gain_max: largest analogue gain.
    """

    enabled: bool = False
    target_mean: float = 0.35
    time_constant_s: float = 0.2
    exposure_min_s: float = 2e-5
    exposure_max_s: float = 0.01
    gain_min: float = 1.0
    gain_max: float = 16.0

    def __post_init__(self) -> None:
        require(isinstance(self.enabled, bool), "sensor.auto_exposure.enabled",
                f"must be true or false, got {self.enabled!r}")
        t = self.target_mean
        require(isinstance(t, (int, float)) and math.isfinite(t) and 0 < t < 1,
                "sensor.auto_exposure.target_mean", f"must lie in (0, 1), got {t!r}")
        for name in ("time_constant_s", "exposure_min_s", "exposure_max_s", "gain_min",
                     "gain_max"):
            _finite_nonneg(getattr(self, name), f"auto_exposure.{name}", positive=True)
        require(self.exposure_max_s >= self.exposure_min_s, "sensor.auto_exposure.exposure_max_s",
                f"must be >= exposure_min_s = {self.exposure_min_s}")
        require(self.gain_max >= self.gain_min, "sensor.auto_exposure.gain_max",
                f"must be >= gain_min = {self.gain_min}")


@dataclass(frozen=True)
class SensorConfig:
    """The sensor, its read-out and its timing (the ``sensor:`` block of the camera file).

    Attributes:
        exposure_s: exposure time t_e [s] (> 0); the initial one under auto-exposure.
        analog_gain: analogue gain g (> 0), 1 = full well at the ADC's full scale.
        full_well_e: saturation capacity [e-].
        read_noise_e: temporal dark noise [e- rms].
        dark_current_e_per_s: dark current [e-/s].
        white_rate_e_per_s: electrons per second a render-white (255) surface sends into a pixel
            on the axis: the scene's brightness (light level x quantum efficiency x pixel area).
        adc_bits: ADC resolution [bits], 8..16.
        shot_noise: ``gaussian``, ``poisson`` or ``none`` (see the module docstring).
        response_gamma: encoding gamma (> 0): grey = (DN / DN_max)^(1 / gamma).
        response_table: optional curve values in [0, 1], non-decreasing, at equally spaced
            inputs from 0 to 1 (>= 2 values); replaces the gamma.
        vignetting: strength s >= 0 of the fall-off cos(theta)^(4 s) (1: the natural cos^4 law).
        defocus_px: the lens's defocus as a Gaussian blur of the optical image, sigma in sensor
            pixels at the image centre (>= 0; 0: in focus).
        jpeg_quality: optional JPEG quality 1..100 (None: raw frames).
        auto_exposure: the auto-exposure loop.
        latency_s: capture-to-command latency [s] (>= 0; the runner's frame FIFO, latency.py).
    """

    exposure_s: float = 0.004
    analog_gain: float = 1.0
    full_well_e: float = 10500.0
    read_noise_e: float = 2.3
    dark_current_e_per_s: float = 5.0
    white_rate_e_per_s: float = 1.5e6
    adc_bits: int = 10
    shot_noise: str = "gaussian"
    response_gamma: float = 1.0
    response_table: tuple[float, ...] | None = None
    vignetting: float = 0.25
    defocus_px: float = 0.0
    jpeg_quality: int | None = None
    auto_exposure: AutoExposureConfig = field(default_factory=AutoExposureConfig)
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        _finite_nonneg(self.exposure_s, "exposure_s", positive=True)
        _finite_nonneg(self.analog_gain, "analog_gain", positive=True)
        _finite_nonneg(self.full_well_e, "full_well_e", positive=True)
        _finite_nonneg(self.white_rate_e_per_s, "white_rate_e_per_s", positive=True)
        for name in ("read_noise_e", "dark_current_e_per_s", "vignetting", "latency_s",
                     "defocus_px"):
            _finite_nonneg(getattr(self, name), name)
        require(isinstance(self.adc_bits, int) and not isinstance(self.adc_bits, bool)
                and 8 <= self.adc_bits <= 16, "sensor.adc_bits",
                f"must be a whole number of bits in [8, 16], got {self.adc_bits!r}")
        require(self.shot_noise in SHOT_NOISE, "sensor.shot_noise",
                f"unknown {self.shot_noise!r}; known: {', '.join(SHOT_NOISE)}")
        _finite_nonneg(self.response_gamma, "response_gamma", positive=True)
        if self.response_table is not None:
            t = np.asarray(self.response_table, dtype=float)
            require(t.ndim == 1 and t.size >= 2, "sensor.response_table",
                    "must be a list of at least 2 values")
            require(bool(np.all(np.isfinite(t))) and bool(np.all((t >= 0) & (t <= 1))),
                    "sensor.response_table", "values must be finite and lie in [0, 1]")
            require(bool(np.all(np.diff(t) >= 0)), "sensor.response_table",
                    "must be non-decreasing")
        if self.jpeg_quality is not None:
            q = self.jpeg_quality
            require(isinstance(q, int) and not isinstance(q, bool) and 1 <= q <= 100,
                    "sensor.jpeg_quality", f"must be a whole number in [1, 100], got {q!r}")
        require(isinstance(self.auto_exposure, AutoExposureConfig), "sensor.auto_exposure",
                "must be an auto-exposure block")

    @staticmethod
    def ideal() -> SensorConfig:
        """The identity sensor: grey = the render's grey level, bit for bit."""
        return SensorConfig(exposure_s=1.0, analog_gain=1.0, full_well_e=255.0, read_noise_e=0.0,
                            dark_current_e_per_s=0.0, white_rate_e_per_s=255.0, adc_bits=8,
                            shot_noise="none", response_gamma=1.0, vignetting=0.0,
                            latency_s=0.0)

    @property
    def dn_max(self) -> int:
        """The ADC's full scale 2^bits - 1 [DN]."""
        return (1 << self.adc_bits) - 1

    def system_gain(self, gain: np.ndarray | float) -> np.ndarray:
        """K = g (2^bits - 1) / full_well [DN/e-] of analogue gain(s) g."""
        return np.asarray(gain, dtype=np.float64) * (self.dn_max / self.full_well_e)

    def response_lut(self) -> np.ndarray:
        """The response curve and the 8-bit conversion as a table (2^bits,) uint8 of DN."""
        x = np.arange(self.dn_max + 1, dtype=np.float64) / self.dn_max
        if self.response_table is not None:
            t = np.asarray(self.response_table, dtype=float)
            y = np.interp(x, np.linspace(0.0, 1.0, t.size), t)
        elif self.response_gamma == 1.0:
            y = x
        else:
            y = x ** (1.0 / self.response_gamma)
        return np.rint(255.0 * y).astype(np.uint8)


def standard_normal(rng: np.random.Generator, out: np.ndarray) -> None:
    """Fill ``out`` (float32, any shape) with standard normal draws (Box-Muller in float32).

    One ``random_raw`` call of ceil(n / 2) 64-bit words of ``rng``'s bit generator per fill, two
    23-bit uniforms per word (the mantissa of a float in [1, 2)): z = sqrt(-2 ln u1)
    (cos, sin)(2 pi u2), u1 in (0, 1], u2 in [0, 1). Normal up to float32 rounding, the tail cut
    at |z| = sqrt(46 ln 2) = 5.65 (1.6e-8 of the draws would lie beyond); 4-5x faster than
    numpy's float32 ziggurat.
    """
    require(out.dtype == np.float32 and out.flags.c_contiguous, "out",
            "must be a C-contiguous float32 array")
    flat = out.reshape(-1)
    n = flat.size
    h = (n + 1) // 2
    bits = rng.bit_generator.random_raw(h).view(np.uint32)
    np.right_shift(bits, np.uint32(9), out=bits)
    np.bitwise_or(bits, np.uint32(0x3F800000), out=bits)
    u = bits.view(np.float32)  # in [1, 2)
    r, th = u[:h], u[h:]
    np.subtract(np.float32(2.0), r, out=r)  # u1 in (0, 1]
    np.log(r, out=r)
    r *= np.float32(-2.0)
    np.sqrt(r, out=r)
    th -= np.float32(1.0)
    th *= np.float32(2.0 * math.pi)
    m = n - h
    np.cos(th, out=flat[:h])
    flat[:h] *= r
    np.sin(th[:m], out=flat[h:])
    flat[h:] *= r[:m]


class FrameReadOut:
    """Scratch buffers of one frame (H, W) and the read-out of a frame on them, in place."""

    def __init__(self, sensor: SensorConfig, gain_map: np.ndarray | None, lut: np.ndarray,
                 shape: tuple[int, int]) -> None:
        self.sensor, self.gain_map, self.lut = sensor, gain_map, lut
        self.noisy = sensor.shot_noise != "none" or sensor.read_noise_e > 0
        self.mu = np.empty(shape, np.float32)
        self.sd = np.empty(shape, np.float32) if self.noisy else self.mu
        self.z = np.empty(shape, np.float32) if self.noisy else self.mu
        self.dn = np.empty(shape, np.uint16)
        # a linear 8-bit response is rint(DN 255 / dn_max): in float32 where that equals the table
        # for every code (3 passes instead of a 2-byte gather)
        self._to_grey: np.float32 | None = None
        if lut.dtype == np.uint8:
            c = np.float32(255.0 / sensor.dn_max)
            codes = np.arange(sensor.dn_max + 1, dtype=np.float32)
            if np.array_equal(np.rint(codes * c).astype(np.uint8), lut):
                self._to_grey = c

    def __call__(self, radiance: np.ndarray, exposure_s: float, gain: float,
                 rng: np.random.Generator | None, out: np.ndarray) -> float:
        """One frame: ``radiance`` (H, W) float32 to ``out`` (H, W) grey; returns the sum of DN.

        Electrons in float32 in the order of the formula, then DN.
        """
        import cv2

        s = self.sensor
        k = np.float32(s.system_gain(gain))
        mu = self.mu
        np.multiply(radiance, np.float32(exposure_s * s.white_rate_e_per_s / 255.0), out=mu)
        if self.gain_map is not None:
            mu *= self.gain_map
        dark = s.dark_current_e_per_s * exposure_s
        if dark:
            mu += np.float32(dark)
        e = mu
        if self.noisy:
            assert rng is not None
            sd, z = self.sd, self.z
            if s.shot_noise == "poisson":
                np.copyto(sd, rng.poisson(mu), casting="unsafe")
                e = sd
                if s.read_noise_e > 0:
                    standard_normal(rng, z)
                    z *= np.float32(s.read_noise_e)
                    e += z
            else:
                var = np.float32(s.read_noise_e ** 2)
                standard_normal(rng, z)
                if s.shot_noise == "gaussian":  # sd = sqrt(max(mu_e, 0) + read^2)
                    cv2.max(mu, 0.0, sd)  # cv2's max and sqrt: numpy's values, 2-5x faster
                    sd += var
                    cv2.sqrt(sd, sd)
                    z *= sd
                else:
                    z *= np.sqrt(var)
                e += z
        e *= k
        # DN = clip(rint(K min(e, fw)), 0, dn_max) = clip(rint(K e), 0, min(rint(K fw), dn_max))
        # (K > 0: min and rint commute with the product, each rounded in float32)
        top = min(float(np.rint(np.float32(s.full_well_e) * k)), float(s.dn_max))
        np.rint(e, out=e)
        np.clip(e, 0, top, out=e)
        total = float(cv2.sumElems(e)[0])  # whole numbers summed in float64: exact
        if self._to_grey is not None:
            e *= self._to_grey
            np.rint(e, out=e)
            np.copyto(out, e, casting="unsafe")
        else:
            np.copyto(self.dn, e, casting="unsafe")
            np.take(self.lut, self.dn, out=out, mode="clip")  # in range: clipped above
        return total


def read_out(radiance: np.ndarray, gain_map: np.ndarray | None, sensor: SensorConfig,
             exposure_s: np.ndarray, gain: np.ndarray, rng: np.random.Generator | None,
             lut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sensor frames from relative radiance, the formula of the module docstring.

    Frame by frame, in place on one frame's scratch buffers (they stay in the cache), in DN
    units: mu = K mu_e, noise sd = sqrt(K mu + K^2 read^2) (Gaussian), one uniform draw per
    frame for its normals (:func:`standard_normal`).

    Args:
        radiance: (B, H, W) float32 grey levels in [0, 255] on the sensor's pixel grid.
        gain_map: (H, W) float32 relative illumination (vignetting), or None for 1.
        sensor: the sensor.
        exposure_s: (B,) exposure times [s].
        gain: (B,) analogue gains.
        rng: source of the noise (None only when the sensor has no noise).
        lut: :meth:`SensorConfig.response_lut`.

    Returns:
        frames (B, H, W) of ``lut``'s dtype and the mean linear signal (B,) as a fraction of
        full scale (what auto-exposure measures).
    """
    b, h, w = radiance.shape
    t = np.asarray(exposure_s, dtype=np.float64).reshape(b)
    g = np.asarray(gain, dtype=np.float64).reshape(b)
    frames = np.empty((b, h, w), lut.dtype)
    mean = np.empty(b)
    frame = FrameReadOut(sensor, gain_map, lut, (h, w))
    for i in range(b):
        mean[i] = frame(radiance[i], float(t[i]), float(g[i]), rng, frames[i])
    mean /= h * w
    return frames, mean / sensor.dn_max


def jpeg_roundtrip(frames: np.ndarray, quality: int) -> np.ndarray:
    """Frames (B, H, W) uint8 encoded as JPEG at ``quality`` and decoded (``cv2.imencode``)."""
    import cv2

    out = np.empty_like(frames)
    params = [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)]
    for i, frame in enumerate(frames):
        ok, buf = cv2.imencode(".jpg", frame, params)
        require(bool(ok), "sensor.jpeg_quality", "OpenCV could not encode the frame")
        out[i] = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)
    return out
