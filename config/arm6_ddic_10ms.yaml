# ddic on the 6-joint arm (PUMA 560, config/arm6_plant.yaml) at Ts = 10 ms, one node per joint.
# Written by `python -m flexarm_control.experiments.arm6_tuning --sample-time 0.01`
# (the procedure of docs/arm6.md at this Ts): J = M_ii at the nominal pose, poles
# s*(-10,-40,-80,-300) rad/s, s from the velocity-quantum rule and at most
# 1.5 * 1 ms / Ts = 0.15 (the study's poles per sample), own gains from the
# stability conditions with the model's disturbance rate bound. Per joint:
#   joint1: J 3.663 kg m^2, s 0.15, T 25.57 N m, Delta1 188.6 N m/s, limit 97.6 N m
#   joint2: J 4.414 kg m^2, s 0.15, T 63.17 N m, Delta1 163.7 N m/s, limit 186.4 N m
#   joint3: J 0.9378 kg m^2, s 0.15, T 12.17 N m, Delta1 45.58 N m/s, limit 89.4 N m
#   joint4: J 0.1925 kg m^2, s 0.15, T 1.216 N m, Delta1 6.848 N m/s, limit 24.2 N m
#   joint5: J 0.1713 kg m^2, s 0.15, T 0.9148 N m, Delta1 6.406 N m/s, limit 20.1 N m
#   joint6: J 0.1941 kg m^2, s 0.15, T 1.251 N m, Delta1 9.388 N m/s, limit 21.3 N m
joint1_controller:
  ros__parameters:
    joint_name: joint1
    controller_type: ddic
    sample_time: 0.01
    gains:
      c: 7.52840872
      ke: 0.57
      k: 6.61731173
      inertia: 3.66312541
      output_limit: 97.6
      disturbance_rate_bound: 188.593384
joint2_controller:
  ros__parameters:
    joint_name: joint2
    controller_type: ddic
    sample_time: 0.01
    gains:
      c: 7.52840872
      ke: 0.57
      k: 5.74497933
      inertia: 4.41374193
      output_limit: 186.4
      disturbance_rate_bound: 163.731911
joint3_controller:
  ros__parameters:
    joint_name: joint3
    controller_type: ddic
    sample_time: 0.01
    gains:
      c: 7.52840872
      ke: 0.57
      k: 1.59942973
      inertia: 0.937841575
      output_limit: 89.4
      disturbance_rate_bound: 45.5837472
joint4_controller:
  ros__parameters:
    joint_name: joint4
    controller_type: ddic
    sample_time: 0.01
    gains:
      c: 7.52840872
      ke: 0.57
      k: 0.240281185
      inertia: 0.192531706
      output_limit: 24.2
      disturbance_rate_bound: 6.84801376
joint5_controller:
  ros__parameters:
    joint_name: joint5
    controller_type: ddic
    sample_time: 0.01
    gains:
      c: 7.52840872
      ke: 0.57
      k: 0.224766691
      inertia: 0.171348452
      output_limit: 20.1
      disturbance_rate_bound: 6.40585069
joint6_controller:
  ros__parameters:
    joint_name: joint6
    controller_type: ddic
    sample_time: 0.01
    gains:
      c: 7.52840872
      ke: 0.57
      k: 0.329391083
      inertia: 0.194104506
      output_limit: 21.3
      disturbance_rate_bound: 9.38764587
