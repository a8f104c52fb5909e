# Table I as the paper trained it, each baseline's curve only as far as its paper 90 % point
# (issue 30): the paper's training (50 epochs, Adam lr 1e-3, batch 32) on the shipped network,
# 3 seeds. Relative to the paper (sweep_paper.yaml):
#   - methods: the four baselines, VSA-100 and SA-100, each with BC and DAgger (no S = 50/200,
#     no state+ methods);
#   - seeds: 3 instead of 10;
#   - baselines: BC, DAgger and DR+BC M = 5 rounds of K = 10 demonstrations (to 50, where the
#     paper's DAgger reaches 90 % with noise), DR+DAgger M = 12 rounds of K = 10 (to 120, its
#     90 % point with wind), instead of 15 x 10 (150); evaluated after every round;
#   - training in fp32 on every CPU (as the main job: the result does not depend on whether the
#     CPU has bf16).
# Unchanged: VSA/SA M = 2, K = 1, trained incrementally; 50 epochs, lr 1e-3, batch 32; 20
# evaluation episodes per domain on the shared seeds; full 30 s episodes; the same expert,
# environment and networks. One job (a method and seed, all its rounds) per core, one thread;
# a job resumes from its last finished round, a rerun of the same command skips finished jobs.
# Cost per job, and which jobs fit in a 3-hour session on one core: docs/evaluation.md
# ("paper_curves").
base: paper
preset: paper_curves
methods: [bc, dagger, dr+bc, dr+dagger, vsa-100+bc, vsa-100+dagger, sa-100+bc, sa-100+dagger]
seeds: [0, 1, 2]
baselines: {rounds: 5, demos_per_round: 10}
schedules:
  dr+dagger: {rounds: 12, demos_per_round: 10}
out: runs/paper-curves
run:
  train: {precision: fp32}
