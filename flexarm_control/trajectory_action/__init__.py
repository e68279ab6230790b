"""
FollowJointTrajectory in front of the joint controllers, as joint_trajectory_controller.

The ROS-free core of the ``trajectory_action`` node: goal validation
(:mod:`.validation`), tolerances (:mod:`.tolerances`) and the execution state machine
(:mod:`.execution`), mirroring ros2_controllers' jazzy joint_trajectory_controller.
"""
