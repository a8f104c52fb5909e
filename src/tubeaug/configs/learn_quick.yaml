# The default main job: finishes in about 10 minutes on 2 CPU cores (measured in docs/learning.md).
# Reduced relative to the paper: fewer tube samples per step and fewer epochs, one round.
preset: quick
methods: [vsa-50+bc, bc]
seed: 0
out: runs/learn
render_workers: 1
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  train:
    epochs: 15
    batch_size: 32
    lr: 0.001
