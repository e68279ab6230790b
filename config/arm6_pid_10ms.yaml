# pid on the 6-joint arm (PUMA 560, config/arm6_plant.yaml) at Ts = 10 ms, one node per joint.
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
    controller_type: cascaded_pid
    sample_time: 0.01
    gains:
      position_kp: 7.52840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.133333333
      velocity_kp: 208.798148
      velocity_ki: 315.299734
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 97.6
joint2_controller:
  ros__parameters:
    joint_name: joint2
    controller_type: cascaded_pid
    sample_time: 0.01
    gains:
      position_kp: 7.52840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.133333333
      velocity_kp: 251.58329
      velocity_ki: 379.908276
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 186.4
joint3_controller:
  ros__parameters:
    joint_name: joint3
    controller_type: cascaded_pid
    sample_time: 0.01
    gains:
      position_kp: 7.52840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.133333333
      velocity_kp: 53.4569698
      velocity_ki: 80.7237444
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 89.4
joint4_controller:
  ros__parameters:
    joint_name: joint4
    controller_type: cascaded_pid
    sample_time: 0.01
    gains:
      position_kp: 7.52840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.133333333
      velocity_kp: 10.9743072
      velocity_ki: 16.5719676
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 24.2
joint5_controller:
  ros__parameters:
    joint_name: joint5
    controller_type: cascaded_pid
    sample_time: 0.01
    gains:
      position_kp: 7.52840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.133333333
      velocity_kp: 9.76686174
      velocity_ki: 14.7486409
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 20.1
joint6_controller:
  ros__parameters:
    joint_name: joint6
    controller_type: cascaded_pid
    sample_time: 0.01
    gains:
      position_kp: 7.52840872
      position_kd: 0.0790800857
      derivative_filter_time: 0.133333333
      velocity_kp: 11.0639568
      velocity_ki: 16.7073447
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 21.3
