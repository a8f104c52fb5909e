"""What the camera looks at, lowest first:

* :mod:`~tubeaug.vision.worlds.placement`: a mesh file's up axis and similarity into the world.
* :mod:`~tubeaug.vision.worlds.world`: ``World`` (a grayscale triangle mesh), ``WorldConfig``
  (which world, placed how) and ``Degradation`` (its imperfections as configuration).
* :mod:`~tubeaug.vision.worlds.meshops`: weld, subset, subdivide;
  :mod:`~tubeaug.vision.worlds.degrade`: the seeded imperfections (holes, vertex noise, texture
  blur and resolution, misalignment), World -> World.
* :mod:`~tubeaug.vision.worlds.room`: the procedural default room.
* :mod:`~tubeaug.vision.worlds.references` and :mod:`~tubeaug.vision.worlds.meshfile`: mesh file
  I/O (OBJ + MTL, PLY, GLB/glTF in; OBJ + MTL + PNG out).
* :mod:`~tubeaug.vision.worlds.coverage`: whether a world lies under the flight.
* :mod:`~tubeaug.vision.worlds.loader`: ``build_world(WorldConfig)``, the room or a file, placed
  and degraded.

The degradations live here, not in a sub-package of their own: ``WorldConfig`` holds a
``Degradation`` and the loader applies it, while the operations take and return Worlds, so a
separate sub-package would both import this one and be imported by it.
"""
