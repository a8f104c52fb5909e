# The robustness envelope of the main job's policies (run `make run` first): the expert, the
# VSA-100+BC policy learned from ONE demonstration through its own reconstruction, and plain BC
# on the same demonstration; only flown here, in the true room. Six families, 29 levels, 20
# episodes each on the shared evaluation seeds (what a level means: docs/evaluation.md).
preset: main
out: runs/envelope-main
policies:
  vsa-100+bc: runs/learn
  bc: runs/learn/bc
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
