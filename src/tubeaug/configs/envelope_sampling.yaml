# Does sampling VSA's tube samples from the empirical tube (calibrated on nonlinear flights)
# make the policy more robust to wind? The main job's policy (Monte Carlo tube) beside the same
# job with --task.expert.sampling-tube empirical --out runs/learn-empirical (one method), under
# the wind families of the standard envelope (its levels), with the expert.
base: standard
preset: sampling
out: runs/envelope-sampling
policies:
  vsa-100+bc: runs/learn
  vsa-100+bc, empirical tube: runs/learn-empirical
families: [wind, wind_period]
