# The camera study's "pinhole + wide camera look + light fields" policies (two seeds) on the
# envelope-camera cells its design failed, same protocol (TEST block, 40 episodes, noise+wind).
# Stopped after 4 of its 18 policy jobs (docs/results/envelope-camera-wide-look-light-fields/);
# rerunning the command resumes it.
base: camera
preset: camera_wide
out: runs/envelope-camera-wide-look-light-fields
policies:
  wide-look-lf-seed-0: runs/study-camera/pinhole-wide-camera-look-light-fields/seed_0
  wide-look-lf-seed-1: runs/study-camera/pinhole-wide-camera-look-light-fields/seed_1
families: [wind, light_lamp_off, light_shadow_over, camera_vignetting, camera_exposure_up]
levels:
  wind: [0.25]
