"""Luminance textures: :mod:`~tubeaug.vision.textures.mosaic` (procedural, locally unique photo
mosaics of the default room) and :mod:`~tubeaug.vision.textures.image_files` (texture image
files, 8/16-bit and OpenEXR, as the camera's Rec. 601 luminance)."""
