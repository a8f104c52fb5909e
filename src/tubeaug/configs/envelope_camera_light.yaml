# A design choice for the envelope's failing cells, on the VALIDATION seed block (the test
# block confirms the choice afterwards with --preset camera and the chosen policies): the
# camera study's chosen design against its candidates for uneven light (strong light fields),
# both seeds each (run `tubeaug study --preset camera` first), 40
# noise+wind episodes per (policy, family, level): a lamp off, a shadow, a stop more exposure,
# stronger vignetting, and gusts at W's bound.
preset: camera_light
out: runs/envelope-camera-light
policies:
  chosen-seed-0: runs/study-camera/pinhole-camera-look/seed_0
  chosen-seed-1: runs/study-camera/pinhole-camera-look/seed_1
  strong-lf-seed-0: runs/study-camera/pinhole-camera-look-strong-light-fields/seed_0
  strong-lf-seed-1: runs/study-camera/pinhole-camera-look-strong-light-fields/seed_1
world: {lighting: lamps_and_window}
families: [wind, light_lamp_off, light_shadow_over, camera_exposure_up, camera_vignetting]
levels:
  wind: [0.25]
eval_episodes: 40
seed_block: validation
workers: 2
