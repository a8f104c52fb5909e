# The default main job: under 3 minutes on 2 CPU cores (173 s measured: docs/results.md).
# Reduced relative to the paper's VSA protocol: 6 epochs instead of 50, one round (M = 1)
# instead of 2, BC instead of DAgger. S = 100 as in the paper, batch 32 (the paper's; batch 128
# measured worse with one demonstration: docs/learning.md). Training uses both cores (the jobs
# run one after the other). 10 epochs (--run.train.epochs 10, 271 s) track closer (expert gap
# 1.1 / 10.9 % against 22.5 / 28.1 %) at the same success. Plain BC is trained on at least 30k
# samples (100 epochs of its 300 rows; VSA sees 182k), so that it fits its data.
preset: quick
methods: [vsa-100+bc, bc]
seed: 0
out: runs/learn
render_workers: 1
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  min_train_samples: 30000
  train:
    epochs: 6
    batch_size: 32
    lr: 0.001
    threads: 2
