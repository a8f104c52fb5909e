"""The default demonstration's reconstruction meets the acceptance bounds (slow: ~2-3 min)."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.mark.slow
def test_default_demonstration_meets_the_acceptance_bounds(tmp_path: Path) -> None:
    from tubeaug.experiments.demo_flight import demonstration_images
    from tubeaug.reconstruction.config import ReconstructionConfig
    from tubeaug.reconstruction.pipeline import reconstruct
    from tubeaug.vision.worlds.meshfile import load_mesh_world
    from tubeaug.vision.worlds.world import WorldConfig

    flight, evaluation = demonstration_images()
    rep = reconstruct(flight, ReconstructionConfig(progress=False), tmp_path, evaluation)
    assert rep.registered_fraction >= 0.95
    assert rep.camera_centre_error_median_m <= 0.05
    assert rep.coverage >= 0.9
    assert rep.accuracy_median_m <= 0.03
    # the walls the demonstration saw are in the mesh: few white pixels along the reference,
    # more in the tube (views of wall parts the demonstration never saw)
    assert rep.reference_views is not None and rep.tube_views is not None
    assert rep.reference_views.white_fraction <= 0.05
    assert rep.tube_views.white_fraction <= 0.15
    assert rep.tube_views.mae_grey_nonwhite is not None
    assert rep.tube_views.mae_grey_nonwhite <= 8
    assert load_mesh_world(WorldConfig(source=rep.mesh)).n_triangles == rep.triangles
