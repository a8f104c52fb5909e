# The main job with the tube samples rendered from the TRUE room instead of the reconstruction
# (what a user with a scanned or modelled room does); otherwise the fast preset's settings.
base: fast
preset: true_room
out: runs/learn-true-room
tube_images: {kind: "true"}
