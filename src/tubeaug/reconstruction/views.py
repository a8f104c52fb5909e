"""Policy-camera views of the reconstruction against the true world: errors and a contact sheet."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tubeaug.reconstruction.evaluate import photometric_errors, tube_states
from tubeaug.reconstruction.records import EvaluationInputs
from tubeaug.reconstruction.stages import atomic_path
from tubeaug.vision.world import World

SHEET_VIEWS = 6


def compare_views(recon: World, true: World, evaluation: EvaluationInputs, sheet: Path
                  ) -> tuple[dict, Path]:
    """Photometric errors along the reference and at tube samples; a contact sheet PNG.

    The sheet shows pairs (true, reconstructed) of ``SHEET_VIEWS`` reference views and as many
    tube-sample views, side by side.

    Returns:
        ({"reference_views": {...}, "tube_views": {...} or None}, path of the sheet).
    """
    from tubeaug.vision.renderer import Renderer
    from tubeaug.vision.sheets import contact_sheet

    cam = evaluation.policy_camera
    ref = evaluation.reference
    tube = None
    if evaluation.tube_half_widths is not None:
        tube = tube_states(ref, evaluation.tube_half_widths, evaluation.tube_samples,
                           evaluation.seed)
    with Renderer(recon, cam, max_batch=512) as r_rec, Renderer(true, cam, max_batch=512) as r_true:
        ref_rec, ref_true = r_rec.render_states(ref), r_true.render_states(ref)
        out = {"reference_views": photometric_errors(ref_rec, ref_true), "tube_views": None}
        pick = np.linspace(0, len(ref) - 1, SHEET_VIEWS).round().astype(int)
        tiles, labels = [], []
        for i in pick:
            tiles += [ref_true[i], ref_rec[i]]
            labels += [f"true ref {i}", f"recon ref {i}"]
        if tube is not None:
            tube_rec, tube_true = r_rec.render_states(tube), r_true.render_states(tube)
            out["tube_views"] = photometric_errors(tube_rec, tube_true)
            for i in range(min(SHEET_VIEWS, len(tube))):
                tiles += [tube_true[i], tube_rec[i]]
                labels += [f"true tube {i}", f"recon tube {i}"]
    image = contact_sheet(np.stack(tiles), labels, cols=6)
    with atomic_path(sheet) as tmp:
        image.save(tmp, format="PNG")
    return out, Path(sheet)
