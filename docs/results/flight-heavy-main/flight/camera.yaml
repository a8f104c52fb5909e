image_width: 320
image_height: 240
camera_name: flight
camera_matrix:
  rows: 3
  cols: 3
  data:
  - 108.0
  - 0.0
  - 160.5
  - 0.0
  - 108.0
  - 119.0
  - 0.0
  - 0.0
  - 1.0
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
  - -0.12
  - 0.015
  - 0.0005
  - -0.0003
  - 0.0
rectification_matrix:
  rows: 3
  cols: 3
  data:
  - 1.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
projection_matrix:
  rows: 3
  cols: 4
  data:
  - 108.0
  - 0.0
  - 160.5
  - 0.0
  - 0.0
  - 108.0
  - 119.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  - 0.0
sensor:
  exposure_s: 0.004
  analog_gain: 1.0
  full_well_e: 10500.0
  read_noise_e: 2.3
  dark_current_e_per_s: 5.0
  white_rate_e_per_s: 1500000.0
  adc_bits: 10
  shot_noise: gaussian
  response_gamma: 1.0
  response_table: null
  vignetting: 0.25
  defocus_px: 0.0
  jpeg_quality: null
  auto_exposure:
    enabled: true
    target_mean: 0.35
    time_constant_s: 0.2
    exposure_min_s: 2.0e-05
    exposure_max_s: 0.01
    gain_min: 1.0
    gain_max: 16.0
  latency_s: 0.03
mounting:
  T_BC:
  - 0.0
  - -1.0
  - 0.0
  - 0.0
  - -1.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - -1.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 1.0
  near: 0.01
  far: 10.0
render_oversample: 1.0
