# The paper's whole chain with the comparison beside it: the fast job's chain (one
# demonstration -> its own reconstruction -> VSA-100+BC augmented from it -> evaluation in the
# TRUE room) at the reconstruction study's chosen training (30 epochs, cosine learning rate),
# and the same method augmented from the true room (compare_true_room), so the table shows what
# the reconstruction costs.
base: fast
preset: reconstruction
methods: [vsa-100+bc]
out: runs/learn-reconstruction
compare_true_room: true
run:
  # unlike the fast preset: no minimum of training samples, tube samples in the tube's own
  # section, the unseen pixels left white, the default precision
  min_train_samples: 0
  tube_scale: null
  fill_unseen: false
  train:
    epochs: 30
    precision: auto
