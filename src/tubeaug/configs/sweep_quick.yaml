# A reduced run of the paper's protocol (sweep_paper.yaml), one worker per core; costs:
# docs/evaluation.md and docs/results.md. Reduced relative to the paper:
#   - methods: 8 instead of 18: BC, DAgger, DR+BC, DR+DAgger, VSA-50+{BC,DAgger} (S = 50
#     tube samples per step; not 100/200), SA-50+{BC,DAgger};
#   - seeds: 2 instead of 10 (the 95 % intervals are correspondingly wide);
#   - baselines: M = 5 rounds of K = 4 demonstrations (20 in all) instead of 15 x 10 (150);
#   - VSA/SA: M = 2, K = 1 as in the paper;
#   - training: 10 epochs instead of 50 at batch 32 (the paper's), at least 60,000 samples
#     per round (the early baseline rounds have 1,200 rows), on the fast path.
# Unchanged: 20 evaluation episodes per domain on the shared seeds, lr 1e-3,
# full 30 s episodes, the same expert, environment and networks.
base: paper
preset: quick
methods: [bc, dagger, dr+bc, dr+dagger, vsa-50+bc, vsa-50+dagger, sa-50+bc, sa-50+dagger]
seeds: [0, 1]
baselines: {rounds: 5, demos_per_round: 4}
out: runs/sweep-quick
run:
  min_train_samples: 60000
  train: {epochs: 10}
