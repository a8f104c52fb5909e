# A design choice for the envelope's failing cells, on the VALIDATION seed block (the test
# block confirms a choice afterwards with --preset camera): the camera study's chosen design
# against its candidates: tube samples in twice the tube's section (16 and 48 epochs), the
# light variety (strong light fields + light patches) with it at 48 and 96 epochs, and a 3 px
# input low-pass, alone and with the 2x tube at 48 epochs; then with that, the light variety
# (also on a 12-24-24 network) and a band-pass input (the low-pass and the retinex at 12 px)
# (the strong light fields alone flew the first cells, wind 0.25 and a lamp off at level 1,
# before they made way for these; the light variety with deeper shadows and the band-pass
# with the light variety flew a few cells each: docs/results/envelope-camera-deep-shadows/,
# docs/results/envelope-camera-bandpass-light/); then the band-pass with sensor randomisation
# (exposure up to 2x, the lens's fall-off varied), also with hard shadow edges; both seeds each
# (run `tubeaug study --preset camera` first), 40 noise+wind episodes per (policy, family,
# level): a lamp off, a shadow, a stop more exposure, stronger vignetting, and gusts at W's
# bound.
preset: camera_light
out: runs/envelope-camera-light
policies:
  chosen-seed-0: runs/study-camera/pinhole-camera-look/seed_0
  chosen-seed-1: runs/study-camera/pinhole-camera-look/seed_1
  tube-x2-seed-0: runs/study-camera/pinhole-camera-look-tube-x2/seed_0
  tube-x2-seed-1: runs/study-camera/pinhole-camera-look-tube-x2/seed_1
  light-48-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-strong-light-fields-light-patches-48-epochs/seed_0
  light-48-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-strong-light-fields-light-patches-48-epochs/seed_1
  x2-48-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs/seed_0
  x2-48-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs/seed_1
  light-96-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-strong-light-fields-light-patches-96-epochs/seed_0
  light-96-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-strong-light-fields-light-patches-96-epochs/seed_1
  lowpass-3-seed-0: runs/study-camera/pinhole-camera-look-input-low-pass-3-px/seed_0
  lowpass-3-seed-1: runs/study-camera/pinhole-camera-look-input-low-pass-3-px/seed_1
  x2-48-lowpass-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px/seed_0
  x2-48-lowpass-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px/seed_1
  x2-48-lp-light-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px-light-variety/seed_0
  x2-48-lp-light-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px-light-variety/seed_1
  x2-48-lp-light-wide-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px-light-variety-12-24-24-network/seed_0
  x2-48-lp-light-wide-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px-light-variety-12-24-24-network/seed_1
  x2-48-lp-retinex12-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px-retinex-12-px/seed_0
  x2-48-lp-retinex12-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-input-low-pass-3-px-retinex-12-px/seed_1
  bp-sensor-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-fall-off-variety/seed_0
  bp-sensor-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-fall-off-variety/seed_1
  bp-shadow-seed-0: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-fall-off-variety-shadow-edges/seed_0
  bp-shadow-seed-1: runs/study-camera/pinhole-camera-look-tube-x2-48-epochs-band-pass-exposure-and-fall-off-variety-shadow-edges/seed_1
world: {lighting: lamps_and_window}
families: [wind, light_lamp_off, light_shadow_over, camera_exposure_up, camera_vignetting]
levels:
  wind: [0.25]
eval_episodes: 40
seed_block: validation
workers: 2
