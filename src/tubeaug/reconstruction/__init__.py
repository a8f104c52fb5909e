"""Photogrammetric reconstruction of the room from one demonstration's camera images.

As in the paper, the mesh whose views the tube-guided augmentation renders is reconstructed from
the demonstration's own images: sparse structure from motion (pycolmap), aligned to the vehicle's
ESTIMATED poses; dense stereo depth (OpenCV SGBM) fused in a TSDF (Open3D); a decimated mesh
with a texture atlas baked from the images; written as OBJ + MTL + PNG for
``tubeaug.vision.meshfile``.

Entry point: :func:`tubeaug.reconstruction.pipeline.reconstruct` (plain arrays in a
:class:`~tubeaug.reconstruction.records.FlightImages`);
:func:`tubeaug.reconstruction.demo.reconstruct_demonstration` from the expert's demonstration or a
dataset's (``tubeaug reconstruct``).
"""
