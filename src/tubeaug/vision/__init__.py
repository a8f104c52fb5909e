"""Vision: the downward camera, the worlds it sees and a fast headless batched renderer.

Sub-packages, lowest first (each imports only those above it in this list; within ``vision``
nothing imports a trajectory, a controller or the loop):

* :mod:`~tubeaug.vision.camera`: the camera. :mod:`~tubeaug.vision.camera.pinhole`:
  ``CameraConfig`` (intrinsics, T_BC), ``camera_poses`` (T_IC = T_IB(x) T_BC), ``project``, the
  OpenGL matrices, ``ImageSource`` (states to images);
  :mod:`~tubeaug.vision.camera.photometric`: the photometric camera model (gain, gamma, offset,
  blur, noise), one formula for the deployment cameras (numpy) and the training jitter (torch).
* :mod:`~tubeaug.vision.textures`: luminance textures. :mod:`~tubeaug.vision.textures.mosaic`:
  the procedural photo mosaics of the default room; :mod:`~tubeaug.vision.textures.image_files`:
  texture image files (8/16-bit, OpenEXR) as luminance.
* :mod:`~tubeaug.vision.worlds`: what the camera looks at. ``World`` and ``WorldConfig``
  (:mod:`~tubeaug.vision.worlds.world`), ``build_world`` (:mod:`~tubeaug.vision.worlds.loader`):
  the procedural room or a mesh file (:mod:`~tubeaug.vision.worlds.meshfile`, with
  :mod:`~tubeaug.vision.worlds.references` and :mod:`~tubeaug.vision.worlds.placement`), seeded
  imperfections (:mod:`~tubeaug.vision.worlds.degrade`, on :mod:`~tubeaug.vision.worlds.meshops`)
  and whether a world lies under the flight (:mod:`~tubeaug.vision.worlds.coverage`).
* :mod:`~tubeaug.vision.render`: the renderers. The contract
  :class:`~tubeaug.vision.render.base.ViewRenderer`; ``Renderer`` (one EGL context, batched;
  :mod:`~tubeaug.vision.render.renderer`, on :mod:`~tubeaug.vision.render.glraw` and
  :mod:`~tubeaug.vision.render.culling`) and ``RendererPool`` (worker processes;
  :mod:`~tubeaug.vision.render.pool`).
* :mod:`~tubeaug.vision.sheets`: single views and contact sheets from plain states, as PNG (the
  views along a reference are chosen in :mod:`tubeaug.experiments.sheets`).

Sub-packages re-export nothing: every import names the module that defines the name, so that
importing a camera or a world never loads the renderer (moderngl, EGL).
"""
