# The camera study's design chosen in its first round (the main job's until the band-pass
# design replaced it: --preset camera_bandpass) under the deployment changes of issue 27 (run
# `tubeaug study --preset camera` first): its two seeds' VSA-100+BC policies (one demonstration
# each, flown through the vehicle's real camera in the lit room, reconstructed from their own
# frames, tube samples rendered from the reconstruction with the calibrated camera's look)
# and the expert, on the TEST seed block (no design choice saw it), 40 episodes per (policy,
# family, level), all in noise+wind: each lighting family of docs/lighting.md and each
# camera-setting family of docs/camera.md at levels 1 and 2 (the policies fly through the
# camera their files carry, changed by the family), and gusts at W's bound (0.20 and 0.25 m g).
preset: camera
out: runs/envelope-camera
policies:
  seed-0: runs/study-camera/pinhole-camera-look/seed_0
  seed-1: runs/study-camera/pinhole-camera-look/seed_1
world: {lighting: lamps_and_window}
families: [wind, light_dimmed, light_lamp_off, light_lamp_added, light_sun_moved,
           light_shadow_over, camera_exposure_up, camera_exposure_down, camera_vignetting,
           camera_defocus, camera_latency, camera_mounting, camera_compression]
levels:
  wind: [0.20, 0.25]
eval_episodes: 40
seed_block: test
workers: 2
