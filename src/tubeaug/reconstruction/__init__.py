"""Photogrammetric reconstruction of the room from one demonstration's camera images.

As in the paper, the mesh whose views the tube-guided augmentation renders is reconstructed from
the demonstration's own images: sparse structure from motion (pycolmap), aligned to the vehicle's
ESTIMATED poses; dense stereo depth (OpenCV SGBM) fused in a TSDF (Open3D); a decimated mesh
with a texture atlas baked from the images; written as OBJ + MTL + PNG for
``tubeaug.vision.meshfile``.

Entry point: :func:`reconstruct` (plain arrays in a :class:`FlightImages`);
:func:`tubeaug.reconstruction.demo.demonstration_images` makes the default input from the expert.
"""

from tubeaug.reconstruction.config import (
                                           FusionConfig,
                                           ReconstructionConfig,
                                           SfmConfig,
                                           StereoConfig,
                                           TextureConfig,
)
from tubeaug.reconstruction.pipeline import reconstruct
from tubeaug.reconstruction.records import EvaluationInputs, FlightImages
from tubeaug.reconstruction.report import ReconstructionReport

__all__ = [
    "EvaluationInputs", "FlightImages", "FusionConfig", "ReconstructionConfig",
    "ReconstructionReport", "SfmConfig", "StereoConfig", "TextureConfig", "reconstruct",
]
