# The test-block confirmation of the design chosen on the validation block in the camera study
# (run `tubeaug study --preset camera` first): tube samples in 2x the tube's section, 48
# epochs, a band-pass input (a 3 px low-pass, then the retinex at 12 px) and sensor
# randomisation around the calibrated camera (exposure up to 2x, the lens's fall-off varied);
# its two seeds' VSA-100+BC policies and the expert on the TEST seed block (no design choice
# saw it), the protocol of `--preset camera` (the earlier design): 40 noise+wind episodes per
# (policy, family, level), each lighting family and each camera-setting family at levels 1 and
# 2, gusts at W's bound (0.20 and 0.25 m g).
preset: camera_bandpass
out: runs/envelope-camera-bandpass
policies:
  seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-fall-off-variety/seed_0
  seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-fall-off-variety/seed_1
world: {lighting: lamps_and_window}
families: [wind, light_dimmed, light_lamp_off, light_lamp_added, light_sun_moved,
           light_shadow_over, camera_exposure_up, camera_exposure_down, camera_vignetting,
           camera_defocus, camera_latency, camera_mounting, camera_compression]
levels:
  wind: [0.20, 0.25]
eval_episodes: 40
seed_block: test
workers: 2
