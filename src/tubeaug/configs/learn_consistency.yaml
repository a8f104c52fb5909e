# The main job's chain with the camera study's design for light that changes across the image
# (docs/results/camera/README.md, "The consistency loss: its weight, and which head it holds"):
# the quick job's band-pass network and random cameras, trained 96 epochs instead of 48 with a
# paired consistency loss (train.consistency: half of each batch copied under a random light
# step, a hard-edged shadow across the image, and the squared difference of the auxiliary state
# head's normalised outputs between each image and its copy added to the loss at weight 1, the
# action head u left free). On the validation block it holds a shadow over a quarter of the
# room (95 / 97.5 % of the noise+wind episodes on two seeds, the quick job's design 47.5 / 65)
# and 25 of the 26 lighting, camera and gust cells at >= 90 % (the quick job's design 23); it
# trains about 2.5-2.9x as long as the quick job. On the test block: this job 100 / 100 % on
# 100 episodes per domain, and the study's two policies of this design all 26 cells at >= 90 %
# on both seeds (docs/results.md, "The light-step consistency job").
base: quick
preset: consistency
out: runs/learn-consistency
run:
  train:
    epochs: 96
    consistency: {weight: 1.0, u: false}
