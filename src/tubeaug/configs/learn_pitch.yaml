# The main job in a texture-poor room: the default room's size, placement and lights, its floor
# a striped sports pitch with white lines (mowing stripes 1 m wide, a few grey levels apart; boundary, half-way line, centre circle) under plain painted walls and ceiling
# (world.style: pitch, src/tubeaug/vision/textures/plain.py). Structure from motion cannot
# register its images; the reconstruction falls back to the estimated poses (path.json:
# triangulation or a floor plane and walls textured from the frames; docs/reconstruction.md).
# Otherwise the fast preset's settings (the main job's before its consistency loss). Results: docs/results/texture-poor/.
base: fast
preset: pitch
out: runs/learn-pitch
world: {style: pitch, lighting: lamps_and_window}
