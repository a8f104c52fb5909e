# The paper's whole chain with the comparison beside it: the quick main job's chain (one
# demonstration -> its own reconstruction -> VSA-100+BC augmented from it -> evaluation in the
# TRUE room) at the reconstruction study's chosen training (30 epochs, cosine learning rate),
# and the same method augmented from the true room (compare_true_room), so the table shows what
# the reconstruction costs. About 15 minutes on 2 CPU cores (estimated, not timed).
preset: reconstruction
methods: [vsa-100+bc]
seed: 0
out: runs/learn-reconstruction
render_workers: 1
reconstruct: {}
compare_true_room: true
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  train:
    epochs: 30
    lr_schedule: cosine
    batch_size: 32
    lr: 0.001
    threads: 2
    photometric: {p: 0.8}
