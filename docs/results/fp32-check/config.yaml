# The previous training path (fp32, contiguous NCHW, plain Adam, lazy HDF5 reads, no runtime
# tuning; batch 32, one thread) on the first round of the standard sweep's VSA-100+BC and
# SA-100+BC jobs: the same demonstrations, samples, seeds and evaluation episodes, so each
# job is comparable with the standard sweep's round 0 (the fast path).
preset: fp32-check
methods: [vsa-100+bc, sa-100+bc]
seeds: [0, 1, 2]
augmented: {rounds: 1, demos_per_round: 1}
baselines: {rounds: 1, demos_per_round: 10}
out: runs/fp32-check
backend: local
run:
  eval_episodes: 20
  evaluate_every_round: true
  min_train_samples: 60000
  train:
    epochs: 10
    batch_size: 32
    lr: 0.001
    precision: fp32
    channels_last: false
    fused_optimizer: false
    in_memory: false
    tune_runtime: false
