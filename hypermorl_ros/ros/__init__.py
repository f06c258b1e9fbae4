"""ROS 2 serving: the MuJoCo sim bridge, the preference-conditioned controller, MCAP logs."""
