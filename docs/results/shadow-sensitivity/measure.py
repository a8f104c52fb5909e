"""Why a shadow over a quarter of the room fails the chosen design: two measurements on the
camera study's chosen-design policies (run from the repository root after ``tubeaug study
--preset camera``; writes ``sensitivity.json`` and, with ``--flights``, ``flights.json``).

1. Open loop: the demonstration's own 300 frames (the policy's 64 x 64 view of the true room)
   with a brightness change laid on them, the deployed policy (eval mode) on the changed and
   the unchanged frames: mean |du| per command, mean |d position estimate| of its auxiliary
   state head. A change of the whole frame against a step across it.
2. The input itself: the normalised correlation (median over the frames) of the band-pass
   image (the 3 px low-pass, the log, less its 12 px Gaussian local mean) of a changed frame
   with that of the unchanged one, whole frame and within 10 px of the step; beside it the
   same for an edge-aware local mean (a piecewise bilateral filter in the log, Durand & Dorsey
   2002: 8 levels, range sigma 0.35), which follows a step of the light instead of
   blurring it into the texture.
3. In flight (``--flights``): the first validation episodes (noise+wind) in the true room
   under the lighting family ``shadow_over`` level 1 and under the nominal lighting, through
   the vehicle's camera as the envelope flies them; per episode its outcome and the state
   head's altitude error (estimate - truth) where it is largest, and the x there (the
   canopy's edge is at x = -3 m).
"""

import json
import sys
from pathlib import Path

import h5py
import numpy as np
import torch

from tubeaug.envs.task import build_task
from tubeaug.experiments.envelope import deployment_world
from tubeaug.experiments.learn import main_job_config
from tubeaug.learning.deployment.agents import PolicyAgent
from tubeaug.learning.deployment.inference import TorchPolicy
from tubeaug.learning.networks.policy import load_policy
from tubeaug.vision.onboard.camera import CameraSession

CHOSEN = Path("runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-"
              "fall-off-variety")
#: the policies measured open loop: the chosen design, the same trained with the light
#: patches' hard shadow edges on half of the jittered images (p_shadow 0.5), and with the
#: consistency loss to light steps at weights 1 and 4 (train.consistency), and at weight 1 over
#: 96 epochs
POLICIES = {"chosen design": CHOSEN,
            "chosen design + shadow edges": CHOSEN.with_name(CHOSEN.name + "-shadow-edges"),
            "chosen design + step consistency 1": CHOSEN.with_name(
                CHOSEN.name + "-step-consistency-1"),
            "chosen design + step consistency 4": CHOSEN.with_name(
                CHOSEN.name + "-step-consistency-4"),
            "chosen design + step consistency 1, 96 epochs": CHOSEN.with_name(
                CHOSEN.name.replace("48-epochs", "96-epochs") + "-step-consistency-1")}
HERE = Path(__file__).parent
torch.set_num_threads(1)


def changes() -> dict[str, np.ndarray]:
    cols = np.arange(64)[None, None, None, :]
    rows = np.arange(64)[None, None, :, None]
    return {"whole frame x0.33": np.full((1, 1, 64, 64), 0.33),
            "left half x0.33 (hard step)": np.where(cols < 32, 0.33, 1.0),
            "left quarter x0.33": np.where(cols < 16, 0.33, 1.0),
            "top half x0.33": np.where(rows < 32, 0.33, 1.0),
            "left half x0.33, 3 px soft edge": 0.33 + 0.67 / (1 + np.exp(-(cols - 32) / 3.0)),
            "left half x0.6": np.where(cols < 32, 0.6, 1.0)}


def open_loop() -> list[dict]:
    out = []
    for (label, folder), seed in ((kv, s) for kv in POLICIES.items() for s in (0, 1)):
        if not (folder / f"seed_{seed}" / "round_00" / "train" / "policy.pt").is_file():
            continue  # a condition the study has not trained (yet)
        policy = load_policy(folder / f"seed_{seed}" / "round_00" / "train" / "policy.pt").eval()
        # the chosen design's demonstration frames for both (the same demonstration per seed)
        with h5py.File(CHOSEN / f"seed_{seed}" / "round_00" / "data.h5", "r") as f:
            g = f["demos/000000"]
            image = g["image"][:].astype(float)
            other = torch.from_numpy(g["other"][:]).float()
            ref = torch.from_numpy(g["reference"][:]).float()

        def run(im: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            u8 = torch.from_numpy(np.clip(np.rint(im), 0, 255).astype(np.uint8))
            with torch.no_grad():
                u, s = policy(u8, other, ref)
            return u.numpy(), s.numpy()

        u0, s0 = run(image)
        for name, factor in changes().items():
            u1, s1 = run(image * factor)
            du = np.abs(u1 - u0).astype(float).mean(0)
            dpos = np.abs(s1 - s0)[:, :3].astype(float).mean(0)
            out.append({"policy": label, "seed": seed, "change": name,
                        "mean_abs_du": [round(float(v), 4) for v in du],
                        "mean_abs_dpos_m": [round(float(v), 4) for v in dpos]})
            print(label, seed, name, out[-1]["mean_abs_du"], out[-1]["mean_abs_dpos_m"])
    return out


def representation() -> list[dict]:
    from tubeaug.learning.networks.image_layers import LOG_OFFSET, GaussianBlur, GaussianSmoothing

    local = GaussianSmoothing(12.0)

    def log_image(im: torch.Tensor) -> torch.Tensor:
        return torch.log(GaussianBlur(3.0)(im) + LOG_OFFSET)

    def band_pass(im: torch.Tensor) -> torch.Tensor:
        y = log_image(im)
        return y - local(y)

    def bilateral(im: torch.Tensor, sr: float = 0.35, k: int = 8) -> torch.Tensor:
        y = log_image(im)
        lo, hi = y.amin((-2, -1), keepdim=True), y.amax((-2, -1), keepdim=True)
        levels = lo + (hi - lo) * torch.linspace(0, 1, k).view(1, k, 1, 1)
        g = torch.exp(-0.5 * ((y - levels) / sr) ** 2)
        base_k = local(g * y) / local(g).clamp_min(1e-6)
        t = ((y - lo) / ((hi - lo) / (k - 1)).clamp_min(1e-6)).clamp(0, k - 1 - 1e-6)
        k0 = t.floor().long()
        a = t - k0
        return y - ((1 - a) * base_k.gather(1, k0) + a * base_k.gather(1, k0 + 1))

    def ncc(a: torch.Tensor, b: torch.Tensor, mask: torch.Tensor | None = None) -> float:
        a, b = a - a.mean((-2, -1), keepdim=True), b - b.mean((-2, -1), keepdim=True)
        if mask is not None:
            a, b = a * mask, b * mask
        num = (a * b).sum((-2, -1))
        return float((num / ((a * a).sum((-2, -1)) * (b * b).sum((-2, -1))).sqrt()).median())

    with h5py.File(CHOSEN / "seed_0" / "round_00" / "data.h5", "r") as f:
        x = torch.from_numpy(f["demos/000000/image"][:]).float()
    near = ((torch.arange(64).view(1, 1, 1, 64) - 32).abs() < 10).float().expand_as(x)
    out = []
    for name in ("left half x0.33 (hard step)", "left half x0.33, 3 px soft edge",
                 "left half x0.6"):
        changed = (x * torch.from_numpy(changes()[name]).float()).round().clamp(0, 255)
        for label, fn in (("band-pass", band_pass), ("edge-aware local mean", bilateral)):
            a, b = fn(x), fn(changed)
            out.append({"change": name, "input": label, "ncc": round(ncc(a, b), 3),
                        "ncc_near_step": round(ncc(a, b, near), 3)})
            print(out[-1])
    return out


class Recorder(TorchPolicy):
    """The torch runner, keeping the state head's estimate of every call."""

    def __init__(self, policy: torch.nn.Module) -> None:
        super().__init__(policy)
        self.estimates: list[np.ndarray] = []

    def predict(self, inputs):  # type: ignore[no-untyped-def]
        self._inputs.fill(inputs)
        with torch.inference_mode():
            u, s = self.policy(*self._host)
        self.estimates.append(s.numpy()[0].copy())
        return np.minimum(np.maximum(u.numpy()[0].astype(float), self._lower), self._upper)


def flights(episodes: int) -> list[dict]:
    cfg = main_job_config()
    task = build_task(cfg.task)
    out = []
    for seed in (0, 1):
        policy = load_policy(CHOSEN / f"seed_{seed}" / "round_00" / "train" / "policy.pt")
        for family in ("light_shadow_over", None):
            world = cfg.world if family is None else deployment_world(cfg.world, family, 1.0)
            with CameraSession(world, cfg.camera_model, cfg.camera, task.flight.dt) as cam:
                for k in range(episodes):
                    runner = Recorder(policy)
                    ep = task.fly([PolicyAgent(runner)], [1_000_000 + k], "noise+wind",
                                  render=cam.source)[0]
                    est = np.array(runner.estimates)
                    dz = est[:, 2] - ep.x[:len(est), 2]
                    worst = int(np.argmax(np.abs(dz)))
                    out.append({"seed": seed, "lighting": family or "nominal", "episode": k,
                                "outcome": ep.outcome.name.lower(), "steps": len(est),
                                "worst_dz_m": round(float(dz[worst]), 3),
                                "x_at_worst_m": round(float(ep.x[worst, 0]), 2),
                                "mean_abs_dz_m": round(float(np.abs(dz).mean()), 3)})
                    print(out[-1], flush=True)
    return out


if __name__ == "__main__":
    (HERE / "sensitivity.json").write_text(json.dumps(
        {"open_loop": open_loop(), "input": representation()}, indent=1) + "\n")
    if "--flights" in sys.argv:
        (HERE / "flights.json").write_text(json.dumps(flights(10), indent=1) + "\n")
