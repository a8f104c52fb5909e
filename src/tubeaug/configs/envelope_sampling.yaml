# Does sampling VSA's tube samples from the empirical tube (calibrated on nonlinear flights)
# make the policy more robust to wind? The main job's policy (Monte Carlo tube) beside the same
# job with --task.expert.sampling-tube empirical --out runs/learn-empirical (one method), under
# the wind families of the envelope, with the expert.
preset: sampling
out: runs/envelope-sampling
policies:
  vsa-100+bc: runs/learn
  vsa-100+bc, empirical tube: runs/learn-empirical
families: [wind, wind_period]
levels:
  wind: [0.0, 0.075, 0.15, 0.20, 0.25, 0.30]
  wind_period: [1.0, 2.0, 4.0, 8.0]
eval_episodes: 20
mismatch_domain: noise
