# The default hexarotor 30 % heavier (1.69 kg: a 0.39 kg payload, inertia scaled with the mass)
# on rotors spun up to 1026 rad/s (sqrt(1.3) x 900), so that the thrust range stays 0.23..2.00 x
# the weight; its expert and tube are designed for it by `--vehicle` (docs/flight-logs.md).
mass_kg: 1.69
arm_length_m: 0.23
inertia_kg_m2: [0.01066, 0.01066, 0.01638]
rotors: 6
thrust_coefficient_n_per_rad2_s2: 5.248e-6
rotor_speed_min_rad_s: 348.6
rotor_speed_max_rad_s: 1026.0
drag_linear_n_s_m: 0.1
drag_quadratic_n_s2_m2: 0.01
attitude_time_constant_s: 0.132
max_tilt_cmd_rad: 0.9
