# The paper's evaluation protocol (SV-C): every method of Table I plus the state-input SA
# variants, 10 seeds; VSA/SA: M = 2 rounds of K = 1 demonstration, trained incrementally;
# the others: M = 15 rounds of K = 10 demonstrations, trained from scratch on all data so far;
# 50 epochs, Adam lr 1e-3, batch 32; 20 evaluation episodes per deployment domain.
# 180 jobs; per-job costs: docs/evaluation.md and docs/results.md. Large enough to want a Ray
# cluster (--backend ray --ray-address HOST:PORT) or a GPU (--device cuda).
preset: paper
methods: [bc, dagger, dr+bc, dr+dagger,
          vsa-50+bc, vsa-50+dagger, vsa-100+bc, vsa-100+dagger, vsa-200+bc, vsa-200+dagger,
          sa-50+bc, sa-50+dagger, sa-100+bc, sa-100+dagger, sa-200+bc, sa-200+dagger,
          state+bc, state+dagger]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
augmented: {rounds: 2, demos_per_round: 1}
baselines: {rounds: 15, demos_per_round: 10}
out: runs/sweep-paper
backend: local
run:
  eval_episodes: 20
  evaluate_every_round: true
  train:
    epochs: 50
    batch_size: 32
    lr: 0.001
