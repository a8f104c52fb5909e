"""The camera: :mod:`~tubeaug.vision.camera.pinhole` (intrinsics, mounting, poses, projection,
the OpenGL matrices, ``ImageSource``) and :mod:`~tubeaug.vision.camera.photometric` (the
photometric camera model shared by deployment cameras and training jitter); the real camera
(lens, sensor, exposure, latency, model, formation, rectify: docs/camera.md)."""
