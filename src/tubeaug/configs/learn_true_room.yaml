# The main job with the tube samples rendered from the TRUE room instead of the reconstruction
# (what a user with a scanned or modelled room does); otherwise the quick preset's settings.
preset: true_room
methods: [vsa-100+bc, bc]
seed: 0
out: runs/learn-true-room
render_workers: 1
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  min_train_samples: 30000
  tube_scale: 1.5
  fill_unseen: true
  train:
    epochs: 16
    lr_schedule: cosine
    batch_size: 32
    lr: 0.001
    threads: 2
    # fp32 on every CPU, as the quick preset (why: learn_quick.yaml)
    precision: fp32
    photometric: {p: 0.8}
