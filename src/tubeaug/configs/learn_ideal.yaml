# The main job of the rounds before real cameras: the fast job's chain with the policy's ideal
# 64 x 64 pinhole as the vehicle's camera (the reconstruction's images from a separate ideal
# 320 x 240, 130 deg camera at the true states), in the unlit room, the tube samples as ideal
# renders of the reconstruction. Its results are docs/results/learn-quick/ (before issue 27).
base: fast
preset: ideal
out: runs/learn-ideal
camera_model: {file: null}
world: {lighting: null}
tube_images: {kind: reconstruction, camera: vehicle}
run:
  camera_look: null
