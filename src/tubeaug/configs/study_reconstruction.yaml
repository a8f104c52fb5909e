# The reconstruction study (docs/results/reconstruction/): a policy from ONE demonstration per
# seed, batch 32, 20 evaluation episodes per domain, 2 seeds; the chosen design (series
# "chosen": VSA-300+BC, 300 tube samples per demonstration step in 1.5 x the tube's box, the
# pixels where the augmentation world has no surface filled with random texture, on the
# shipped network (8-16-16 convs, the first at stride 4, and a 1 x 1 bottleneck to 8 channels;
# the 16-32-32 network with a bottleneck to 16 channels before it flew the same cells:
# docs/results/network-candidates/bottleneck-16-unseen-filled/), each image standardised by
# its own statistics, trained 10 epochs with a cosine learning rate and random cameras) beside the
# previous design (series "current": VSA-100+BC on the dataset-normalised 16-32-32 network of
# policy schema 1, no random cameras, 10 epochs at a constant rate). Both networks are spelled
# out, so the study keeps its meaning when the shipped default changes. Conditions: where the
# tube samples' images come from (the seed's own reconstruction; the true room), the paper's
# setting (trained and deployed in the reconstruction), deployment cameras that differ
# photometrically (these re-evaluate the reconstruction-trained policies in the true room),
# and an imperfect augmentation world (the true room with holes or a blurred texture,
# `tube_images: {kind: degraded}`). A condition says where its tube samples' images come from
# (`tube_images`) and overrides the study's `method` and `run` by dotted paths (`overrides`);
# the deployment cameras evaluate another condition's policies and override nothing.
# Why 1.5 x the tube (`run.tube_scale`): the closed-loop flights leave the
# tube's own box around the demonstration (`tubeaug sample-coverage`); why the fill
# (`fill_unseen`): left white, what no demonstration frame saw teaches the policy that seeing
# more floor than the demonstration means flying lower (docs/results.md). Cost:
# docs/results.md. The candidates this design was chosen from, each a study archive:
# docs/results/network-candidates/ (the same design with the unseen pixels left white:
# tube-1.5-white/).
preset: reconstruction
out: runs/study-reconstruction
method: vsa-100+bc
seeds: [0, 1]
workers: 2
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  train: {epochs: 10, batch_size: 32, threads: 1}
  policy: {conv_channels: [8, 16, 16, 8], conv_kernels: [5, 3, 3, 1],
           conv_strides: [4, 2, 1, 1]}
conditions:
  # the chosen design
  - &chosen {name: "reconstruction, unseen filled", family: reconstruction, series: chosen,
              tube_images: {kind: reconstruction},
              overrides: {method: vsa-300+bc, run.train.epochs: 10,
                          run.train.lr_schedule: cosine, run.train.photometric: {p: 0.8},
                          run.tube_scale: 1.5, run.fill_unseen: true}}
  - {<<: *chosen, name: "true room, unseen filled", family: reference,
     tube_images: {kind: "true"}}
  - {<<: *chosen, name: "reconstruction, deployed in it, unseen filled", family: paper setting,
     deploy_in_reconstruction: true}
  # an imperfect augmentation world: the true room with holes, or with its texture blurred
  - {<<: *chosen, name: "holes 30%, unseen filled", family: "holes [area fraction]", level: 0.3,
     tube_images: {kind: degraded, degrade: {holes: 0.3, max_edge_m: 0.5}}}
  - {<<: *chosen, name: "texture blur 8 cm, unseen filled", family: "texture blur [m]",
     level: 0.08, tube_images: {kind: degraded, degrade: {blur_m: 0.08, max_edge_m: 0.25}}}
  # the previous design, as the baseline
  - &current {name: true room (current), family: reference, series: current,
              overrides: {run.policy: {conv_channels: [16, 32, 32], conv_kernels: [5, 3, 3],
                                       conv_strides: [2, 2, 2], encoder: dense,
                                       image_norm: dataset}}}
  - {<<: *current, name: reconstruction (current), family: reconstruction,
     tube_images: {kind: reconstruction}}
  - {<<: *current, name: holes 30% (current), family: "holes [area fraction]", level: 0.3,
     tube_images: {kind: degraded, degrade: {holes: 0.3, max_edge_m: 0.5}}}
  - {<<: *current, name: texture blur 8 cm (current), family: "texture blur [m]", level: 0.08,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08, max_edge_m: 0.25}}}
  # deployment cameras: the reconstruction-trained policies, flown in the true room
  - &cam {name: "camera gain 0.6, unseen filled", family: camera gain, level: 0.6,
          series: chosen, deploy_camera: {gain: 0.6}, trained_as: "reconstruction, unseen filled"}
  - {<<: *cam, name: "camera gain 1.4, unseen filled", level: 1.4, deploy_camera: {gain: 1.4}}
  - {<<: *cam, name: "camera gamma 0.7, unseen filled", family: camera gamma, level: 0.7,
     deploy_camera: {gamma: 0.7}}
  - {<<: *cam, name: "camera gamma 1.4, unseen filled", family: camera gamma, level: 1.4,
     deploy_camera: {gamma: 1.4}}
  - {<<: *cam, name: "camera blur 1.5 px, unseen filled", family: "camera blur [px]", level: 1.5,
     deploy_camera: {blur_px: 1.5}}
  - {<<: *cam, name: "camera noise 8, unseen filled", family: "camera noise [grey levels]",
     level: 8, deploy_camera: {noise: 8.0}}
  - &camc {name: camera gain 0.6 (current), family: camera gain, level: 0.6, series: current,
           deploy_camera: {gain: 0.6}, trained_as: reconstruction (current)}
  - {<<: *camc, name: camera gain 1.4 (current), level: 1.4, deploy_camera: {gain: 1.4}}
  - {<<: *camc, name: camera gamma 0.7 (current), family: camera gamma, level: 0.7,
     deploy_camera: {gamma: 0.7}}
  - {<<: *camc, name: camera gamma 1.4 (current), family: camera gamma, level: 1.4,
     deploy_camera: {gamma: 1.4}}
  - {<<: *camc, name: camera blur 1.5 px (current), family: "camera blur [px]", level: 1.5,
     deploy_camera: {blur_px: 1.5}}
  - {<<: *camc, name: camera noise 8 (current), family: "camera noise [grey levels]",
     level: 8, deploy_camera: {noise: 8.0}}
