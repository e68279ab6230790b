# dic on the 6-joint arm (PUMA 560, config/arm6_plant.yaml) at Ts = 10 ms, one node per joint.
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
    controller_type: dic
    sample_time: 0.01
    gains:
      c: 7.52840872
      l: 208.798148
      k: 1.01527038
      h: 377.186769
      output_limit: 97.6
      inertia: 3.66312541
      disturbance_rate_bound: 188.593384
joint2_controller:
  ros__parameters:
    joint_name: joint2
    controller_type: dic
    sample_time: 0.01
    gains:
      c: 7.52840872
      l: 251.58329
      k: 0.881431552
      h: 327.463822
      output_limit: 186.4
      inertia: 4.41374193
      disturbance_rate_bound: 163.731911
joint3_controller:
  ros__parameters:
    joint_name: joint3
    controller_type: dic
    sample_time: 0.01
    gains:
      c: 7.52840872
      l: 53.4569698
      k: 0.245394761
      h: 91.1674944
      output_limit: 89.4
      inertia: 0.937841575
      disturbance_rate_bound: 45.5837472
joint4_controller:
  ros__parameters:
    joint_name: joint4
    controller_type: dic
    sample_time: 0.01
    gains:
      c: 7.52840872
      l: 10.9743072
      k: 0.0368654795
      h: 13.6960275
      output_limit: 24.2
      inertia: 0.192531706
      disturbance_rate_bound: 6.84801376
joint5_controller:
  ros__parameters:
    joint_name: joint5
    controller_type: dic
    sample_time: 0.01
    gains:
      c: 7.52840872
      l: 9.76686174
      k: 0.0344851464
      h: 12.8117014
      output_limit: 20.1
      inertia: 0.171348452
      disturbance_rate_bound: 6.40585069
joint6_controller:
  ros__parameters:
    joint_name: joint6
    controller_type: dic
    sample_time: 0.01
    gains:
      c: 7.52840872
      l: 11.0639568
      k: 0.0505372913
      h: 18.7752917
      output_limit: 21.3
      inertia: 0.194104506
      disturbance_rate_bound: 9.38764587
