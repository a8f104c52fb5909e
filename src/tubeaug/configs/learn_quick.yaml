# The default main job: about 7 minutes on 2 CPU cores (402 s measured: docs/results.md).
# Reduced relative to the paper's VSA protocol: 20 epochs instead of 50, one round (M = 1)
# instead of 2, BC instead of DAgger. S = 100 as in the paper. Plain BC is trained on
# at least 150k samples (500 epochs of its 300 rows; VSA sees 600k), so that it fits its data.
preset: quick
methods: [vsa-100+bc, bc]
seed: 0
out: runs/learn
render_workers: 1
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  min_train_samples: 150000
  train:
    epochs: 20
    batch_size: 32
    lr: 0.001
