# The vehicle's camera of the main job: one downward camera, 320 x 240 behind a wide lens
# (fx = fy = 105 px: 113 deg horizontal as a pinhole, 127 deg with the barrel distortion, a
# 2-4 mm M12 lens on a 1/4" global-shutter sensor), rolling the physics of docs/camera.md:
# cos^1 fall-off towards the corners (vignetting 0.25 of the cos^4 law), 4 ms exposure start,
# shot and read noise of a small CMOS pixel (10.5 ke- full well, 2.3 e- read noise, 10-bit ADC),
# auto-exposure with a 0.2 s lag, 30 ms capture-to-command latency (rendered exactly: the
# frame shows the room 30 ms before the step), raw frames (no JPEG). The reconstruction runs on
# its undistorted frames; the policy sees a 64 x 64, 100 deg crop of it (the deployed graph's
# own undistortion, docs/camera.md).
image_width: 320
image_height: 240
camera_name: downward_wide
camera_matrix: {rows: 3, cols: 3, data: [105.0, 0.0, 159.5, 0.0, 105.0, 119.5, 0.0, 0.0, 1.0]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [-0.1, 0.01, 0.0, 0.0, 0.0]}
rectification_matrix: {rows: 3, cols: 3, data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}
projection_matrix: {rows: 3, cols: 4, data: [105.0, 0.0, 159.5, 0.0, 0.0, 105.0, 119.5, 0.0, 0.0, 0.0, 1.0, 0.0]}
sensor:
  exposure_s: 0.004
  analog_gain: 1.0
  full_well_e: 10500.0
  read_noise_e: 2.3
  dark_current_e_per_s: 5.0
  white_rate_e_per_s: 1.5e+6
  adc_bits: 10
  shot_noise: gaussian
  response_gamma: 1.0
  vignetting: 0.25
  jpeg_quality: null
  latency_s: 0.03
  auto_exposure: {enabled: true, target_mean: 0.35, time_constant_s: 0.2, exposure_min_s: 2.0e-5,
                  exposure_max_s: 0.01, gain_min: 1.0, gain_max: 16.0}
mounting:
  T_BC: [0.0, -1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0]
  near: 0.01
  far: 10.0
render_oversample: 1.0
