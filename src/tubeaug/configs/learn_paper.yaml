# The paper's VSA protocol (SV-C): S = 100 samples per step, 50 epochs, batch 32, Adam lr 1e-3,
# M = 2 rounds of K = 1 demonstration, DAgger (beta = 1 then 0), 20 evaluation episodes per
# domain. Cost: docs/results.md; --run.train.device cuda trains on a GPU.
preset: paper
methods: [vsa-100+dagger, vsa-100+bc, bc]
seed: 0
out: runs/learn-paper
render_workers: 2
run:
  rounds: 2
  demos_per_round: 1
  eval_episodes: 20
  train:
    epochs: 50
    batch_size: 32
    lr: 0.001
