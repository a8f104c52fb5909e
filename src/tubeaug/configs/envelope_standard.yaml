# The robustness envelope at its default size: the expert and three policies trained by the
# standard sweep (`tubeaug sweep --preset standard`, seed 0; `--methods vsa-100+bc dagger
# dr+dagger` trains only these): VSA from one demonstration per round (2 rounds), DR+DAgger and
# DAgger at the preset's demonstrations (40); only flown here. Six families, 29 levels, 20
# episodes each on the shared evaluation seeds (what a level means: docs/evaluation.md).
# Results: docs/results/envelope-standard/.
# Repoint a policy with --policies.NAME PATH (a .pt/.onnx file or a run folder); other names
# through --config FILE.
preset: standard
out: runs/envelope-standard
policies:
  vsa-100+bc: runs/sweep-standard/vsa-100+bc/seed_0
  dr+dagger: runs/sweep-standard/dr+dagger/seed_0
  dagger: runs/sweep-standard/dagger/seed_0
families: [wind, wind_period, mass, drag, attitude_tau, noise]
levels:
  wind: [0.0, 0.075, 0.15, 0.20, 0.25, 0.30]
  wind_period: [1.0, 2.0, 4.0, 8.0]
  mass: [-0.2, -0.1, 0.0, 0.1, 0.2]
  drag: [0.5, 1.0, 1.5, 2.0]
  attitude_tau: [-0.3, -0.15, 0.0, 0.15, 0.3]
  noise: [0.5, 0.75, 1.0, 1.25, 1.5]
eval_episodes: 20
mismatch_domain: noise
