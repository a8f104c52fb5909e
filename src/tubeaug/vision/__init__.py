"""Vision: the downward camera, the worlds it sees and a fast headless batched renderer.

* :mod:`~tubeaug.vision.camera`: ``CameraConfig`` (intrinsics, T_BC), ``camera_poses``
  (T_IC = T_IB(x) T_BC), ``project``, the OpenGL matrices.
* :mod:`~tubeaug.vision.world`: ``WorldConfig``, ``World``; :mod:`~tubeaug.vision.loader`:
  ``build_world`` (the procedural room, :mod:`~tubeaug.vision.room`; mesh files,
  :mod:`~tubeaug.vision.meshfile`, with :mod:`~tubeaug.vision.references`,
  :mod:`~tubeaug.vision.teximage` and :mod:`~tubeaug.vision.placement`);
  :mod:`~tubeaug.vision.coverage`: does a world lie under the flight.
* :mod:`~tubeaug.vision.degrade`: seeded mesh imperfections (holes, noise, blur, misalignment),
  on :mod:`~tubeaug.vision.meshops` (subdivision).
* :mod:`~tubeaug.vision.renderer`: ``Renderer`` (one EGL context, batched);
  :mod:`~tubeaug.vision.pool`: ``RendererPool`` (worker processes); both follow
  :class:`~tubeaug.vision.base.ViewRenderer`.
* :mod:`~tubeaug.vision.sheets`: single views and contact sheets as PNG.
"""
