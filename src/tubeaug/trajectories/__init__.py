"""Reference trajectories and the MPC's reference windows X_des_t."""
