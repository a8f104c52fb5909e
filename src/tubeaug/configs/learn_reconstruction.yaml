# The paper's whole chain, end to end: the VSA demonstration (noise domain, true room) ->
# `tubeaug reconstruct` of that flight's own camera images at 320x240 with the expert's
# estimated poses (SfM, dense stereo, TSDF, a 300-triangle textured mesh) -> VSA-100+BC whose
# tube samples are rendered from the reconstruction -> evaluation in the TRUE room. The same
# method augmented from the true room is trained beside it (compare_true_room), so the table
# shows what the reconstruction costs. The policy low-passes its input (1.5 px), which
# removes the fine detail the reconstruction gets wrong (docs/results/reconstruction/).
# Otherwise the quick main job's settings; about 7 minutes on 2 CPU cores.
preset: reconstruction
methods: [vsa-100+bc]
seed: 0
out: runs/learn-reconstruction
render_workers: 1
reconstruct: {}
compare_true_room: true
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  train:
    epochs: 10
    batch_size: 32
    lr: 0.001
    threads: 2
  policy:
    input_blur_px: 1.5
