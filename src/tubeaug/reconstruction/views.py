"""Policy-camera views of the reconstruction against the true world: errors and a contact sheet."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tubeaug.io import atomic_path
from tubeaug.reconstruction.evaluate import (
    photometric_errors,
    seen_by_images,
    tube_states,
)
from tubeaug.reconstruction.raycast import raycasting_scene
from tubeaug.reconstruction.records import EvaluationInputs
from tubeaug.reconstruction.summaries import ViewComparison
from tubeaug.reconstruction.texture import pixel_rays
from tubeaug.vision.camera.pinhole import CameraConfig, camera_poses
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.sheets import contact_sheet
from tubeaug.vision.worlds.world import World

SHEET_VIEWS = 6


def white_seen(recon_views: np.ndarray, states: np.ndarray, camera: CameraConfig, true: World,
               demo: tuple[np.ndarray, np.ndarray, tuple[int, int]]) -> np.ndarray:
    """(B, H, W) bool: white in the reconstruction's view although a demonstration image (true
    poses, K, size in ``demo``) saw the true surface point behind that pixel."""
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    scene = raycasting_scene(true.vertices, true.faces)
    out = np.zeros(recon_views.shape, bool)
    poses = camera_poses(states, camera)
    pts, where = [], []
    for b in range(len(states)):
        white = recon_views[b] == 255
        if not white.any():
            continue
        rays = pixel_rays(poses[b], camera.intrinsics, camera.width, camera.height)[white]
        t = scene.cast_rays(o3c.Tensor(rays, o3c.float32, cpu))["t_hit"].numpy()
        hit = np.isfinite(t)
        pts.append(rays[hit, :3] + rays[hit, 3:] * t[hit, None])
        rr, cc = np.nonzero(white)
        where.append(np.stack([np.full(hit.sum(), b), rr[hit], cc[hit]], 1))
    if pts:
        idx = np.concatenate(where)
        seen = seen_by_images(np.concatenate(pts).astype(float), scene, *demo)
        out[idx[seen, 0], idx[seen, 1], idx[seen, 2]] = True
    return out


def compare_views(recon: World, true: World, evaluation: EvaluationInputs, sheet: Path,
                  demo: tuple[np.ndarray, np.ndarray, tuple[int, int]] | None = None
                  ) -> tuple[ViewComparison, Path]:
    """Photometric errors along the reference and at tube samples; a contact sheet PNG.

    The sheet shows pairs (true, reconstructed) of ``SHEET_VIEWS`` reference views and as many
    tube-sample views, side by side. ``demo`` = (true poses (N, 4, 4), K, (width, height)) of
    the demonstration's images splits the white pixels into photographed and never photographed.

    Returns:
        (the errors of the reference and tube-sample views, path of the sheet).
    """
    cam = evaluation.policy_camera
    ref = evaluation.reference
    tube = None
    if evaluation.tube_half_widths is not None:
        tube = tube_states(ref, evaluation.tube_half_widths, evaluation.tube_samples,
                           evaluation.seed)
    with Renderer(recon, cam, max_batch=512) as r_rec, Renderer(true, cam, max_batch=512) as r_true:
        ref_rec, ref_true = r_rec.render_states(ref), r_true.render_states(ref)
        tube_rec = tube_true = None
        if tube is not None:
            tube_rec, tube_true = r_rec.render_states(tube), r_true.render_states(tube)
    seen_ref = seen_tube = None
    if demo is not None:  # one pass over the demonstration's images for both sets of views
        both = ref_rec if tube is None else np.concatenate([ref_rec, tube_rec])
        states = ref if tube is None else np.concatenate([ref, tube])
        seen = white_seen(both, states, cam, true, demo)
        seen_ref, seen_tube = seen[:len(ref)], seen[len(ref):]
    out = ViewComparison(photometric_errors(ref_rec, ref_true, seen_ref), None)
    pick = np.linspace(0, len(ref) - 1, SHEET_VIEWS).round().astype(int)
    tiles, labels = [], []
    for i in pick:
        tiles += [ref_true[i], ref_rec[i]]
        labels += [f"true ref {i}", f"recon ref {i}"]
    if tube is not None:
        assert tube_rec is not None and tube_true is not None  # rendered with the tube states
        out = ViewComparison(out.reference, photometric_errors(tube_rec, tube_true, seen_tube))
        for i in range(min(SHEET_VIEWS, len(tube))):
            tiles += [tube_true[i], tube_rec[i]]
            labels += [f"true tube {i}", f"recon tube {i}"]
    image = contact_sheet(np.stack(tiles), labels, cols=6)
    with atomic_path(sheet) as tmp:
        image.save(tmp, format="PNG")
    return out, Path(sheet)
