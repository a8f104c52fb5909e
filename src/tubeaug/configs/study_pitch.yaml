# A policy that knows where it is over a texture-poor, periodic floor (issue 28, item 3): the
# main job in the striped pitch (world.style: pitch, the default room's size, lights and
# flight; src/tubeaug/vision/textures/plain.py), one demonstration per seed through the
# vehicle's real camera, each seed's room reconstructed from that demonstration's own frames
# (structure from motion cannot register them: the estimated poses' fallback,
# docs/reconstruction.md), VSA-100+BC trained as the quick main job, evaluated in the TRUE
# pitch on the validation seed block, 2 seeds.
# The diagnosis before it (docs/results/texture-poor/study-mean-texture/, the fallback's
# texture then a weighted mean of the views): the main job's design 30 / 50 % of the
# noise+wind episodes, its tube samples rendered from the TRUE pitch 100 / 100 %: the
# reconstruction's texture failed, not the policy. The condition here is the main job's
# design on the fallback's texture of today (the closest head-on view per texel,
# fallback.texture_weight_power).
preset: pitch
out: runs/study-pitch
method: vsa-100+bc
seeds: [0, 1]
workers: 1
camera_model: {file: downward_wide}
world: {style: pitch, lighting: lamps_and_window}
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  min_train_samples: 30000
  tube_scale: 1.5
  fill_unseen: true
  camera_look: {}
  train: {epochs: 16, lr_schedule: cosine, batch_size: 32, lr: 0.001, threads: 1,
          precision: fp32, photometric: {p: 0.8}}
conditions:
  - {name: main job design, family: pitch, series: current,
     tube_images: {kind: reconstruction, camera: pinhole}}
