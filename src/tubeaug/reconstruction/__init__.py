"""Photogrammetric reconstruction of a room from one flight's camera images and estimated poses.

Images + intrinsics + estimated poses in, a textured mesh and its report out (as COLMAP's and
nerfstudio's pipelines take images and poses): sparse structure from motion (pycolmap), aligned
to the vehicle's ESTIMATED poses; dense stereo depth (OpenCV SGBM) fused in a TSDF (Open3D); a
decimated mesh with a texture atlas baked from the images; written as OBJ + MTL + PNG for
``tubeaug.vision.worlds.meshfile``. The package imports nothing above ``tubeaug.vision``.

Entry point: :func:`tubeaug.reconstruction.pipeline.reconstruct` (plain arrays in a
:class:`~tubeaug.reconstruction.records.FlightImages`), returning a
:class:`~tubeaug.reconstruction.report.ReconstructionReport`. Flying the expert's demonstration
to reconstruct from is a workflow step above the library:
:func:`tubeaug.experiments.demo_flight.reconstruct_demonstration` (``tubeaug reconstruct``).
"""
