# The default hexarotor carrying a 0.39 kg payload (30 % heavier, 1.69 kg) on its own rotors:
# 0.23..1.54 x the weight. No tube fits the thrust command box: `--vehicle` refuses it.
mass_kg: 1.69
arm_length_m: 0.23
inertia_kg_m2: [0.01066, 0.01066, 0.01638]
rotors: 6
thrust_coefficient_n_per_rad2_s2: 5.248e-6
rotor_speed_min_rad_s: 348.6
rotor_speed_max_rad_s: 900.0
drag_linear_n_s_m: 0.1
drag_quadratic_n_s2_m2: 0.01
attitude_time_constant_s: 0.132
max_tilt_cmd_rad: 0.9
