# The camera study (issue 27): one demonstration per seed flown through the vehicle's real
# camera (configs/cameras/downward_wide.yaml: 320 x 240 behind a wide distorting lens,
# vignetting, auto-exposure, noise, 30 ms latency) in the room lit by lamps and a window; each
# seed's room reconstructed from its demonstration's own undistorted frames; VSA-100+BC trained
# as the quick main job (16 epochs, cosine rate, random cameras, tube samples in 1.5 x the
# tube's box, unseen pixels filled), evaluated through the same camera in the true room on the
# validation seed block. The conditions are the candidate designs, all overrides of the
# study's run: the tube samples as ideal renders of the reconstruction (today's design), through
# the calibrated camera's look (`run.camera_look`: its vignetting, an exposure error, its noise,
# the latency as a shift along the velocity), and that with one more remedy each: smooth random
# gain fields across training images (`run.train.photometric.regions`), local contrast
# normalisation at the network's input (`run.policy.image_norm: local`), the expert's own labels
# for the tube samples (`run.tube_label: expert`), 300 tube samples per step (VSA-300).
preset: camera
out: runs/study-camera
method: vsa-100+bc
seeds: [0, 1]
workers: 2
camera_model: {file: downward_wide}
world: {lighting: lamps_and_window}
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  min_train_samples: 30000
  tube_scale: 1.5
  fill_unseen: true
  train: {epochs: 16, lr_schedule: cosine, batch_size: 32, lr: 0.001, threads: 1,
          precision: fp32, photometric: {p: 0.8}}
conditions:
  - {name: ideal renders, family: camera, series: current, tube_images: {kind: reconstruction}}
  - {name: camera look, family: camera, series: candidate,
     tube_images: {kind: reconstruction}, overrides: {run.camera_look: {}}}
  - {name: camera look + light fields, family: camera, series: candidate,
     tube_images: {kind: reconstruction},
     overrides: {run.camera_look: {}, run.train.photometric.regions: {}}}
  - {name: camera look + local contrast, family: camera, series: candidate,
     tube_images: {kind: reconstruction},
     overrides: {run.camera_look: {}, run.policy.image_norm: local}}
  - {name: camera look + expert labels, family: camera, series: candidate,
     tube_images: {kind: reconstruction},
     overrides: {run.camera_look: {}, run.tube_label: expert}}
  - {name: camera look + VSA-300, family: camera, series: candidate,
     tube_images: {kind: reconstruction}, overrides: {run.camera_look: {}, method: vsa-300+bc}}
