"""Two signals from the demonstration alone that could set ``deploy_blur_px`` per run, measured
on the camera study's policies and data (run from the repository root after
``tubeaug study --preset camera``; writes ``signals.json`` beside this file).

1. The sharpness gap: each demonstration frame (the policy's 64 x 64 view of the true room
   through the vehicle's camera) against the augmentation world rendered at the same state
   (the estimator's x_hat, moved back by the camera's latency, as the tube samples are),
   registered by phase correlation (a Fourier shift), compared in a band (DoG 1-4 px of the
   log image). The frame's extra Gaussian blur that maximises the median normalised
   correlation is how much blurrier the world is than the camera at the policy's scale.
2. The open-loop error of the deployed policy on the demonstration's own frames (the only
   labelled images of the true room) for each extra blur: RMS of (u - u_expert) / (0.9, 0.9, 8).
"""

import dataclasses
import json
from pathlib import Path

import cv2
import h5py
import numpy as np
import torch
from scipy.ndimage import fourier_shift, gaussian_filter

from tubeaug.experiments.learn import main_job_config
from tubeaug.learning.networks.policy import load_policy
from tubeaug.vision.camera.formation import constant_velocity_states
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import Degradation, WorldConfig

STUDY = Path("runs/study-camera")
CHOSEN = "pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-fall-off-variety"
SIGMAS = [round(s, 2) for s in np.arange(0.0, 4.01, 0.25)]
EXTRA = [0.0, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0]
SCALE = np.array([0.9, 0.9, 8.0])
torch.set_num_threads(1)


def band(x: np.ndarray) -> np.ndarray:
    log = np.log(x + 2.0)
    return (gaussian_filter(log, (0, 1, 1), mode="nearest")
            - gaussian_filter(log, (0, 4, 4), mode="nearest"))


def sharpness_gap(frames: np.ndarray, renders: np.ndarray) -> dict:
    valid = (renders < 255) & (frames < 250) & (frames > 3)
    rb0, db0 = band(renders), band(gaussian_filter(frames, (0, 1.5, 1.5), mode="nearest"))
    window = cv2.createHanningWindow(frames.shape[1:][::-1], cv2.CV_64F)
    rb, shifts = np.empty_like(rb0), []
    for i in range(len(frames)):
        (dx, dy), _ = cv2.phaseCorrelate(rb0[i], db0[i], window)
        shifts.append(float(np.hypot(dx, dy)))
        rb[i] = np.real(np.fft.ifft2(fourier_shift(np.fft.fft2(rb0[i]), (dy, dx))))
    m = slice(8, -8)
    rb, valid = rb[:, m, m], valid[:, m, m]
    ncc = []
    for s in SIGMAS:
        db = band(frames if s == 0 else gaussian_filter(frames, (0, s, s), mode="nearest"))[:, m, m]
        num = (db * rb * valid).sum((1, 2))
        den = np.sqrt((db ** 2 * valid).sum((1, 2)) * (rb ** 2 * valid).sum((1, 2)))
        ncc.append(float(np.median(num / den)))
    return {"sigma_px": SIGMAS[int(np.argmax(ncc))], "median_ncc": ncc,
            "median_shift_px": float(np.median(shifts))}


def open_loop(folder: Path, demo: h5py.Group) -> list[float]:
    trained = load_policy(folder / "train" / "policy.pt")
    img = torch.from_numpy(demo["image"][:])
    other = torch.from_numpy(demo["other"][:]).float()
    ref = torch.from_numpy(demo["reference"][:]).float()
    errors = []
    for extra in EXTRA:
        p = type(trained)(dataclasses.replace(trained.config, deploy_blur_px=extra))
        p.load_state_dict(trained.state_dict())
        with torch.no_grad():
            u = p.eval()(img, other, ref)[0].numpy()
        errors.append(float(np.sqrt((((u - demo["u"][:]) / SCALE) ** 2).mean())))
    return errors


def main() -> None:
    cfg = main_job_config()
    out = []
    for name, suffix in (("its own reconstruction", ""), ("the 8-cm-blurred texture",
                                                           "-texture-blur-8-cm")):
        for seed in (0, 1):
            folder = STUDY / f"{CHOSEN}{suffix}" / f"seed_{seed}" / "round_00"
            world = (WorldConfig(source=str(STUDY / "reconstructions" / f"seed_{seed}" / "mesh"
                                            / "reconstruction.obj")) if not suffix else
                     dataclasses.replace(cfg.world, degrade=Degradation(blur_m=0.08)))
            with h5py.File(folder / "data.h5", "r") as f:
                demo = f["demos/000000"]
                frames = demo["image"][:, 0].astype(float)
                x_hat = demo["x_hat"][:]
                back = constant_velocity_states(x_hat, np.full((len(x_hat), 1), -0.03))[:, 0]
                with Renderer(world, cfg.camera) as r:
                    renders = r.render_states(back).astype(float)
                row = {"trained_on": name, "seed": seed, "extra_blur_px": EXTRA,
                       "sigmas_px": SIGMAS, **sharpness_gap(frames, renders),
                       "open_loop_rms": open_loop(folder, demo)}
            print(name, seed, "gap", row["sigma_px"], "px; open loop",
                  [round(e, 4) for e in row["open_loop_rms"]])
            out.append(row)
    Path(__file__).with_name("signals.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
