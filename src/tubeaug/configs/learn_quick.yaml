# The default main job (what `make run` runs): the paper's whole chain through ONE real camera
# in a lit room, `--preset fast`'s chain and network (the file says it all: the demonstration
# through the vehicle's downward_wide camera in the room lit by lamps_and_window, the room
# reconstructed from that flight's own frames, VSA-100+BC in 2x the tube's section rendered
# from the reconstruction with its unseen pixels filled and the calibrated camera's look, the
# band-pass network, random cameras around the calibrated one; plain BC beside it; both flown
# in the TRUE room through the same camera model on 20 validation episodes per domain, the
# job's policy on 100 test episodes per domain), trained with the camera study's design for
# light that changes across the image (docs/results/camera/README.md, "The consistency loss:
# its weight, and which head it holds"): 96 epochs instead of 48 with a paired consistency
# loss (train.consistency: half of each batch copied under a random light step, a hard-edged
# shadow across the image, and the squared difference of the auxiliary state head's
# normalised outputs between each image and its copy added to the loss at weight 1, the action
# head u left free). On the validation block it holds a shadow over a quarter of the room (95 /
# 97.5 % of the noise+wind episodes on two seeds; --preset fast's design 47.5 / 65) and 25 of
# the 26 lighting, camera and gust cells at >= 90 % (fast: 23); on the test block the study's
# two policies of this design hold all 26 (fast: 24). It trains 2.5-2.9x as long as fast's
# design: one torch thread for the steps and the next batch prepared beside it on the other
# core (train.prefetch: the random cameras, the copies and the fixed band-pass; the same
# weights bit for bit as without it). Cost and results: docs/results.md, "The main job".
base: fast
preset: quick
out: runs/learn
run:
  train:
    epochs: 96
    consistency: {weight: 1.0, u: false}
    threads: 1
    prefetch: true
