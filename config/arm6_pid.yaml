# pid on the 6-joint arm (PUMA 560, config/arm6_plant.yaml), one node per joint.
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
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 29.3640809
      position_kd: 0.0790800857
      derivative_filter_time: 0.0341842073
      velocity_kp: 814.403942
      velocity_ki: 4796.78278
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 97.6
joint2_controller:
  ros__parameters:
    joint_name: joint2
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 46.5433194
      position_kd: 0.0790800857
      derivative_filter_time: 0.0215667434
      velocity_kp: 1555.37802
      velocity_ki: 14520.6843
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 186.4
joint3_controller:
  ros__parameters:
    joint_name: joint3
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 75.2840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.0133333333
      velocity_kp: 534.569698
      velocity_ki: 8072.37444
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 89.4
joint4_controller:
  ros__parameters:
    joint_name: joint4
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 75.2840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.0133333333
      velocity_kp: 109.743072
      velocity_ki: 1657.19676
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 24.2
joint5_controller:
  ros__parameters:
    joint_name: joint5
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 75.2840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.0133333333
      velocity_kp: 97.6686174
      velocity_ki: 1474.86409
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 20.1
joint6_controller:
  ros__parameters:
    joint_name: joint6
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 75.2840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.0133333333
      velocity_kp: 110.639568
      velocity_ki: 1670.73447
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 21.3
