# The quick main job (the `quick` preset) with its VSA tube samples labelled by the expert
# itself instead of the ancillary law: each sample's label is the RTMPC's command with the
# sample as its state estimate (its QP from that state, the demonstration step's reference
# window; the expert's fallback plan where that QP fails), run.tube_label: expert.
# Everything else is the main job's: the same demonstration, the same 30,000 tube samples in
# 2x the tube's section (only their labels change), the same training budget and the same
# evaluation episodes, so its results compare one to one with the main job's
# (docs/learning.md, "Labels outside the tube"). Plain BC has no tube samples and trains as in
# the main job. Labelling costs about 3 s per demonstration on top of the job.
#   tubeaug learn --config examples/configs/learn_expert_labels.yaml --out runs/learn-expert-labels
base: quick
preset: expert_labels
out: runs/learn-expert-labels
run:
  tube_label: expert
