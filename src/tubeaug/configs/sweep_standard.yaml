# The standard evaluation: the paper's protocol (SV-C) cut to the quick preset's training,
# large enough that the baselines reach, or fail to reach, their 90 % points with intervals that
# say something (one job per core, one thread each; costs: docs/results.md). Relative to the
# paper (sweep_paper.yaml):
#   - methods: the four baselines, VSA-100 and SA-100, each with BC and DAgger (no S = 50/200);
#   - seeds: 3 instead of 10;
#   - baselines: M = 4 rounds of K = 10 demonstrations (40 in all, evaluated after each round)
#     instead of 15 x 10 (150);
#   - VSA/SA: M = 2, K = 1 as in the paper;
#   - training (the quick preset's): 10 epochs instead of 50, batch 32 (the paper's), at least
#     60,000 samples per round (so that the early baseline rounds, 3,000 rows, are not
#     under-trained); the fast path (channels-last, fused Adam, in-memory batches; bf16 where
#     the CPU has it).
# Unchanged: 20 evaluation episodes per domain on the shared seeds, lr 1e-3, full 30 s
# episodes, the same expert, environment and networks.
base: quick
preset: standard
methods: [bc, dagger, dr+bc, dr+dagger, vsa-100+bc, vsa-100+dagger, sa-100+bc, sa-100+dagger]
seeds: [0, 1, 2]
baselines: {rounds: 4, demos_per_round: 10}
out: runs/sweep-standard
