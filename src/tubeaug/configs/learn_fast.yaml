# The main job's chain and design before the light-step consistency loss (the main job until
# stop 40; the base of the presets that fly the chain in other worlds, so that their committed
# records keep their configuration): 48 epochs, no consistency loss, 2.5-2.9x less training
# than the main job (`--preset quick`), at the cost of a shadow over a quarter of the room
# (67.5 / 65 % of the noise+wind test episodes on two seeds, the main job's design 97.5 / 90;
# docs/results.md, "The main job"). What it is: the paper's whole chain through ONE real
# camera in a lit room: the expert flies ONE demonstration in the true room (noise domain), lit by ceiling lamps and a
# window (world.lighting: lamps_and_window, docs/lighting.md), its images taken by the
# vehicle's one camera (camera_model: the shipped downward_wide file: 320 x 240 behind a wide
# distorting lens, vignetting, auto-exposure, shot and read noise, 30 ms latency; the policy
# sees its undistorted 64 x 64 crop; docs/camera.md) -> the room is reconstructed from that
# flight's own frames (flat-fielded, exposure-compensated, undistorted; the expert's estimated
# poses; SfM, stereo, TSDF, a 300-triangle textured mesh) -> VSA-100+BC whose tube samples (in
# 2x the tube's section) are rendered from the reconstruction, the pixels where it has no
# surface filled with random texture (fill_unseen), then given the calibrated camera's look
# (run.camera_look: its vignetting, an exposure error, its noise, its latency; the camera
# study's chosen design, docs/results/camera/) -> plain BC on the same demonstration beside it
# -> both evaluated in the TRUE room through the same camera model (other noise and exposure
# draws) on 20 seeded episodes per domain of the validation seed block, and the VSA policy (the
# job's) on 100 more per domain of the test seed block, which no design choice saw
# (docs/evaluation.md, "Seed blocks").
# The shipped network (conv 8-16-16 with a stride-4 first layer and a 1x1 bottleneck to 8
# channels, the dense layer over the last 8x8 map) behind a band-pass input (a fixed 3 px
# Gaussian low-pass, then the log image less its 12 px local mean: the texture at 3-12 px,
# which the reconstruction reproduces and the room's light does not change), trained with
# random cameras around the calibrated one (train.photometric: exposure up to 2x, so clipped
# highlights, and the lens's fall-off varied) and a cosine learning rate: the camera study's
# design chosen on the validation block (docs/results/camera/README.md, "The band-pass with
# sensor randomisation").
# Reduced relative to the paper's VSA protocol: 48 epochs instead of 50, one round instead of
# 2, BC instead of DAgger; batch 32 as in the paper. Training uses two threads (the jobs run
# one after the other). Plain BC sees at
# least 30k samples. Cost and results: docs/results.md. The earlier ideal job (ideal pinhole,
# unlit room): --preset ideal.
preset: fast
methods: [vsa-100+bc, bc]
seed: 0
out: runs/learn-fast
render_workers: 1
camera_model: {file: downward_wide}
world: {lighting: lamps_and_window}
tube_images: {kind: reconstruction, camera: pinhole}
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  test_episodes: 100
  min_train_samples: 30000
  tube_scale: 2.0
  fill_unseen: true
  camera_look: {}
  train:
    epochs: 48
    lr_schedule: cosine
    batch_size: 32
    lr: 0.001
    threads: 2
    # fp32 on every CPU: one precision everywhere keeps the job's result from depending on the
    # CPU's instruction set (bf16 autocast is used only where the CPU has it; docs/learning.md)
    precision: fp32
    photometric: {p: 0.8, gain: [0.7, 2.0],
                  patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}
  policy: {input_blur_px: 3.0, image_norm: log_local, local_norm_px: 12.0}
