"""ROS plumbing shared by the flexarm nodes: parameters, QoS, message conversions."""
