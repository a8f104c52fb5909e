# The project's default vehicle (the authors' 1.3 kg hexarotor) as a vehicle file:
# 6 rotors of k_f = 5.248e-6 N/(rad/s)^2 between 348.6 and 900 rad/s give 0.30..2.00 x the weight.
mass_kg: 1.3
arm_length_m: 0.23
inertia_kg_m2: [0.0082, 0.0082, 0.0126]
rotors: 6
thrust_coefficient_n_per_rad2_s2: 5.248e-6
rotor_speed_min_rad_s: 348.6
rotor_speed_max_rad_s: 900.0
drag_linear_n_s_m: 0.1
drag_quadratic_n_s2_m2: 0.01
attitude_time_constant_s: 0.132
max_tilt_cmd_rad: 0.9
