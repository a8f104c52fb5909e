# The robustness envelope of the main job's policies (run `make run` first): the expert, the
# VSA-100+BC policy learned from ONE demonstration through its own reconstruction, and plain BC
# on the same demonstration; only flown here, in the true room. The standard envelope's six
# families and 29 levels, 20 episodes each on the shared evaluation seeds (what a level means:
# docs/evaluation.md).
base: standard
preset: main
out: runs/envelope-main
policies:
  vsa-100+bc: runs/learn
  bc: runs/learn/bc
