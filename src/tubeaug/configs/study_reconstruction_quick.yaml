# The previous reconstruction study, cut down (its run with the previous network is committed
# in docs/results/reconstruction-previous/; run today it trains the shipped network; cost:
# docs/results.md): ONE seed, VSA-100+BC from one demonstration, 10 epochs at batch 32, 20
# evaluation episodes per domain in the true room. The two-seed study of the shipped design
# against the previous one: study_reconstruction.yaml.
# Conditions: the augmentation world (`tube_images`: true room, the seed's own reconstruction,
# the true room degraded one way), the remedies as overrides of the study's run (random texture
# where the mesh has no surface, `run.fill_unseen`; a fixed input low-pass,
# `run.policy.input_blur_px`; random cameras in training, `run.train.photometric`) and deployment cameras that differ photometrically
# from the renders (evaluation-only: they re-fly trained policies).
preset: reconstruction_quick
out: runs/study-reconstruction-quick
method: vsa-100+bc
seeds: [0]
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  train: {epochs: 10, batch_size: 32}
conditions:
  - {name: true room, family: reference}
  - {name: true room + jitter, family: reference, series: remedy,
     overrides: {run.train.photometric: {p: 0.8}}}
  - {name: reconstruction, family: reconstruction, level: 0,
     tube_images: {kind: reconstruction}}
  - {name: reconstruction + fill, family: reconstruction, level: 0, series: remedy,
     tube_images: {kind: reconstruction}, overrides: {run.fill_unseen: true}}
  - {name: reconstruction + input blur 1.5 px, family: reconstruction, level: 0,
     series: remedy, tube_images: {kind: reconstruction},
     overrides: {run.policy.input_blur_px: 1.5}}
  - {name: "reconstruction, deployed in it", family: paper setting,
     tube_images: {kind: reconstruction}, deploy_in_reconstruction: true}
  - {name: holes 30%, family: "holes [area fraction]", level: 0.3,
     tube_images: {kind: degraded, degrade: {holes: 0.3, max_edge_m: 0.5}}}
  - {name: holes 30% + fill, family: "holes [area fraction]", level: 0.3, series: remedy,
     tube_images: {kind: degraded, degrade: {holes: 0.3, max_edge_m: 0.5}},
     overrides: {run.fill_unseen: true}}
  - {name: vertex noise 15 cm, family: "vertex noise [m]", level: 0.15,
     tube_images: {kind: degraded, degrade: {vertex_noise_m: 0.15, max_edge_m: 0.5}}}
  - {name: texture blur 8 cm, family: "texture blur [m]", level: 0.08,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}}}
  - {name: shifted 25 cm, family: "misalignment [m]", level: 0.25,
     tube_images: {kind: degraded, degrade: {translation_m: [0.25, 0.0, 0.0]}}}
  - {name: camera gain 0.6, family: camera gain, level: 0.6, deploy_camera: {gain: 0.6},
     trained_as: true room}
  - {name: camera gain 0.6 + jitter, family: camera gain, level: 0.6, series: remedy,
     deploy_camera: {gain: 0.6}, trained_as: true room + jitter}
  - {name: camera gamma 1.4, family: camera gamma, level: 1.4, deploy_camera: {gamma: 1.4},
     trained_as: true room}
  - {name: camera gamma 1.4 + jitter, family: camera gamma, level: 1.4, series: remedy,
     deploy_camera: {gamma: 1.4}, trained_as: true room + jitter}
  - {name: camera blur 1.5 px, family: "camera blur [px]", level: 1.5,
     deploy_camera: {blur_px: 1.5}, trained_as: true room}
  - {name: camera blur 1.5 px + jitter, family: "camera blur [px]", level: 1.5,
     series: remedy, deploy_camera: {blur_px: 1.5}, trained_as: true room + jitter}
  - {name: camera noise 8, family: "camera noise [grey levels]", level: 8,
     deploy_camera: {noise: 8.0}, trained_as: true room}
  - {name: camera noise 8 + jitter, family: "camera noise [grey levels]", level: 8,
     series: remedy, deploy_camera: {noise: 8.0}, trained_as: true room + jitter}
