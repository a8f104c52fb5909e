# The default main job, the paper's whole chain: the expert flies ONE demonstration in the true
# room (noise domain) -> the room is reconstructed from that flight's own camera images
# (320x240, the expert's estimated poses; SfM, stereo, TSDF, a 300-triangle textured mesh) ->
# VSA-100+BC whose tube samples (in 1.5x the tube's section) are rendered from the
# reconstruction, the pixels where it has no surface (what no demonstration frame saw) filled
# with random texture (fill_unseen: left white, they teach the policy that seeing more floor
# than the demonstration means flying lower, docs/results.md) -> plain BC on the same
# demonstration beside it -> both evaluated in the TRUE room on 20 seeded episodes per domain
# of the validation seed block, and the VSA policy (the job's) on 100 more per domain of the
# test seed block, which no design choice saw (docs/evaluation.md, "Seed blocks").
# The shipped network (per-image standardisation, conv 8-16-16 with a stride-4 first layer and
# a 1x1 bottleneck to 8 channels, the dense layer over the last 8x8 map) trained with random
# cameras (train.photometric) and a cosine learning rate. Reduced relative to the paper's VSA
# protocol: 16 epochs instead of 50 (the study's chosen design, docs/results/reconstruction/,
# trains VSA-300 for 10 epochs, about twice these gradient steps), one round instead of 2, BC
# instead of DAgger; batch 32 as in the paper. Training uses two threads (the jobs run one
# after the other). Plain BC sees at least 30k samples. Cost and results: docs/results.md.
# The same job augmented from the true room instead: --preset true_room.
preset: quick
methods: [vsa-100+bc, bc]
seed: 0
out: runs/learn
render_workers: 1
tube_images: {kind: reconstruction}
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  test_episodes: 100
  min_train_samples: 30000
  tube_scale: 1.5
  fill_unseen: true
  train:
    epochs: 16
    lr_schedule: cosine
    batch_size: 32
    lr: 0.001
    threads: 2
    # fp32 on every CPU: one precision everywhere keeps the job's result from depending on the
    # CPU's instruction set (bf16 autocast is used only where the CPU has it; docs/learning.md)
    precision: fp32
    photometric: {p: 0.8}
