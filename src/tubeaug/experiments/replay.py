"""``tubeaug replay``: one episode as a video — what the camera saw beside the top view with the
reference, the MPC's plan and its tube, the wind, the time and the outcome.

The expert flies by default; with a policy file (``policy.pt`` or ``policy.onnx``) the policy
flies and the expert shadows it: at every step the expert computes its plan from the same noisy
measurements and the commands actually applied (as when it labels DAgger data), so the video
shows the tube the MPC would keep around the policy's flight.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.agent import Agent
from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.eval.video import write_episode_video
from tubeaug.eval.video_frames import episode_frames
from tubeaug.learning.deployment.agents import LabellingAgent, PolicyAgent
from tubeaug.learning.deployment.inference import OnnxPolicy, PolicyRunner, TorchPolicy
from tubeaug.learning.networks.policy import load_policy
from tubeaug.sim.disturbances import Domain
from tubeaug.sim.loop import EpisodeResult
from tubeaug.vision.camera.pinhole import EpisodeImages, ImageSource


def policy_runner(path: Path) -> PolicyRunner:
    """A runner of the policy file ``path``: ONNX Runtime for ``.onnx``, torch otherwise."""
    path = Path(path)
    require(path.is_file(), str(path), "policy file does not exist")
    if path.suffix == ".onnx":
        return OnnxPolicy(path)
    return TorchPolicy(load_policy(path))


def replay(task: Task, render: ImageSource, out: Path, domain: str = "noise+wind",
           seed: int = 1_000_000, policy: Path | None = None, title: str | None = None
           ) -> tuple[Path, EpisodeResult]:
    """Fly one episode (the expert, or ``policy`` shadowed by the expert) and write its video.

    Args:
        task: the task.
        render: the camera (a renderer's ``render_states`` or a real camera,
            :class:`~tubeaug.vision.camera.pinhole.EpisodeImages`): the policy's input and the
            video's left panel (a real camera's: the frames the policy acted on).
        out: the MP4 file to write.
        domain: "noise", "noise+wind" or "dr".
        seed: the episode's seed (1_000_000 is the first evaluation episode).
        policy: a policy file; None: the expert flies.
        title: the video's title (default: who flies, the domain and the seed).

    Returns:
        The video's path and the flown episode.
    """
    require(Path(out).suffix == ".mp4", "out", f"must be an .mp4 file, got {out}")
    require(seed >= 0, "seed", f"must be a non-negative integer, got {seed}")
    expert = task.new_expert()
    learner: Agent | None = None
    who = "expert"
    if policy is not None:
        runner = policy_runner(policy)
        observer = task.design.observer() if "state" in runner.input_keys else None
        learner = PolicyAgent(runner, observer)
        who = f"policy {Path(policy).name}"
    agent = LabellingAgent(expert, learner)
    stateful = isinstance(render, EpisodeImages)
    episode = task.fly([agent], [seed], domain, render=render, keep_images=stateful)[0]
    seen: dict[str, Any] = {"render": render}
    if stateful and episode.images is not None:  # what it acted on; the last state's repeated
        kept = episode.images[:, 0]
        seen = {"images": np.concatenate([kept, kept[-1:]])}
    lo, hi = task.flight.constraints.as_box()
    frames = episode_frames(
        episode.x, episode.x_des, task.flight.dt, **seen, lower=lo[:3],
        upper=hi[:3], wind=episode.wind, x_bar_plan=expert.record().x_bar_plan,
        tube_z=task.design.tube.z, outcome=episode.outcome, end_step=episode.n_steps,
        title=title or f"{who}, {Domain(domain)}, seed {seed}")
    return write_episode_video(frames, out, fps=1.0 / task.flight.dt), episode
