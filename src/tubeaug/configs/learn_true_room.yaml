# The main job with the tube samples rendered from the TRUE room instead of the reconstruction
# (what a user with a scanned or modelled room does); otherwise the quick preset's settings.
base: quick
preset: true_room
out: runs/learn-true-room
tube_images: {kind: "true"}
