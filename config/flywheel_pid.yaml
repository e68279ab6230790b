# Cascaded PID (velocity PI inside position PD) for the two-flywheel rig, one node per joint.
# Gains from flexarm_control.controllers.tune_cascaded_pid on each joint's inertia
# (docs/tuning.md): poles (-10, -40, -80, -300)*1.5 rad/s, derivative filter 13.3 ms.
joint1_controller:
  ros__parameters:
    joint_name: joint1
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 75.28
      position_kd: 0.0791
      derivative_filter_time: 0.01333
      velocity_kp: 114.0
      velocity_ki: 1721.5
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 8.0
joint2_controller:
  ros__parameters:
    joint_name: joint2
    controller_type: cascaded_pid
    sample_time: 0.001
    gains:
      position_kp: 75.28
      position_kd: 0.0791
      derivative_filter_time: 0.01333
      velocity_kp: 45.6
      velocity_ki: 688.6
      velocity_feedforward: 1.0
      acceleration_feedforward: 0.0
      output_limit: 5.0
