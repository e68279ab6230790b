# ddic on the 6-joint arm (PUMA 560, config/arm6_plant.yaml), one node per joint.
# Written by `flexarm tune arm6` (flexarm_control/experiments/arm6_tuning.py; the
# procedure in docs/arm6.md): J = M_ii at the nominal pose, poles s*(-10,-40,-80,
# -300) rad/s with s from the velocity-quantum rule, own gains from the stability
# conditions with the model's disturbance rate bound. Per joint:
#   joint1: J 3.663 kg m^2, s 0.5851, T 25.57 N m, Delta1 190.9 N m/s, limit 97.6 N m
#   joint2: J 4.414 kg m^2, s 0.9274, T 63.17 N m, Delta1 164.6 N m/s, limit 186.4 N m
#   joint3: J 0.9378 kg m^2, s 1.5, T 12.17 N m, Delta1 46.33 N m/s, limit 89.4 N m
#   joint4: J 0.1925 kg m^2, s 1.5, T 1.218 N m, Delta1 6.919 N m/s, limit 24.2 N m
#   joint5: J 0.1713 kg m^2, s 1.5, T 0.9148 N m, Delta1 6.467 N m/s, limit 20.1 N m
#   joint6: J 0.1941 kg m^2, s 1.5, T 1.251 N m, Delta1 9.429 N m/s, limit 21.3 N m
joint1_controller:
  ros__parameters:
    joint_name: joint1
    controller_type: ddic
    sample_time: 0.001
    gains:
      c: 29.3640809
      ke: 0.222324887
      k: 1.71697002
      inertia: 3.66312541
      output_limit: 97.6
      disturbance_rate_bound: 190.862582
joint2_controller:
  ros__parameters:
    joint_name: joint2
    controller_type: ddic
    sample_time: 0.001
    gains:
      c: 46.5433194
      ke: 0.352394418
      k: 0.934038706
      inertia: 4.41374193
      output_limit: 186.4
      disturbance_rate_bound: 164.575013
joint3_controller:
  ros__parameters:
    joint_name: joint3
    controller_type: ddic
    sample_time: 0.001
    gains:
      c: 75.2840872
      ke: 0.57
      k: 0.16255903
      inertia: 0.937841575
      output_limit: 89.4
      disturbance_rate_bound: 46.3293235
joint4_controller:
  ros__parameters:
    joint_name: joint4
    controller_type: ddic
    sample_time: 0.001
    gains:
      c: 75.2840872
      ke: 0.57
      k: 0.0242777474
      inertia: 0.192531706
      output_limit: 24.2
      disturbance_rate_bound: 6.91915799
joint5_controller:
  ros__parameters:
    joint_name: joint5
    controller_type: ddic
    sample_time: 0.001
    gains:
      c: 75.2840872
      ke: 0.57
      k: 0.0226929699
      inertia: 0.171348452
      output_limit: 20.1
      disturbance_rate_bound: 6.46749643
joint6_controller:
  ros__parameters:
    joint_name: joint6
    controller_type: ddic
    sample_time: 0.001
    gains:
      c: 75.2840872
      ke: 0.57
      k: 0.0330844958
      inertia: 0.194104506
      output_limit: 21.3
      disturbance_rate_bound: 9.42908131
