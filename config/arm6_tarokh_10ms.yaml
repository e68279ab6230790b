# tarokh on the 6-joint arm (PUMA 560, config/arm6_plant.yaml) at Ts = 10 ms, one node per joint.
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
    controller_type: tarokh
    sample_time: 0.01
    gains:
      lam: 7.52840872
      k: 208.798148
      p: 3663125.41
      q: 3663.12541
      boundary_layer: 0.324696264
      integral_square_limit: 2.15e-05
      integral_abs_limit: 0.00698096967
      output_limit: 97.6
      inertia: 3.66312541
joint2_controller:
  ros__parameters:
    joint_name: joint2
    controller_type: tarokh
    sample_time: 0.01
    gains:
      lam: 7.52840872
      k: 251.58329
      p: 4413741.93
      q: 4413.74193
      boundary_layer: 0.665679738
      integral_square_limit: 2.15e-05
      integral_abs_limit: 0.0143121144
      output_limit: 186.4
      inertia: 4.41374193
joint3_controller:
  ros__parameters:
    joint_name: joint3
    controller_type: tarokh
    sample_time: 0.01
    gains:
      lam: 7.52840872
      k: 53.4569698
      p: 937841.575
      q: 937.841575
      boundary_layer: 0.60346075
      integral_square_limit: 2.15e-05
      integral_abs_limit: 0.0129744061
      output_limit: 89.4
      inertia: 0.937841575
joint4_controller:
  ros__parameters:
    joint_name: joint4
    controller_type: tarokh
    sample_time: 0.01
    gains:
      lam: 7.52840872
      k: 10.9743072
      p: 192531.706
      q: 192.531706
      boundary_layer: 0.293841199
      integral_square_limit: 2.15e-05
      integral_abs_limit: 0.00631758577
      output_limit: 24.2
      inertia: 0.192531706
joint5_controller:
  ros__parameters:
    joint_name: joint5
    controller_type: tarokh
    sample_time: 0.01
    gains:
      lam: 7.52840872
      k: 9.76686174
      p: 171348.452
      q: 171.348452
      boundary_layer: 0.248315533
      integral_square_limit: 2.15e-05
      integral_abs_limit: 0.00533878397
      output_limit: 20.1
      inertia: 0.171348452
joint6_controller:
  ros__parameters:
    joint_name: joint6
    controller_type: tarokh
    sample_time: 0.01
    gains:
      lam: 7.52840872
      k: 11.0639568
      p: 194104.506
      q: 194.104506
      boundary_layer: 0.299801936
      integral_square_limit: 2.15e-05
      integral_abs_limit: 0.00644574162
      output_limit: 21.3
      inertia: 0.194104506
