"""The renderers: the contract :class:`~tubeaug.vision.render.base.ViewRenderer` (camera poses
in, grayscale images out), :class:`~tubeaug.vision.render.renderer.Renderer` (moderngl on one
EGL context, batched; raw GL in :mod:`~tubeaug.vision.render.glraw`, frustum culling of large
meshes in :mod:`~tubeaug.vision.render.culling`) and
:class:`~tubeaug.vision.render.pool.RendererPool` (one renderer per worker process)."""
