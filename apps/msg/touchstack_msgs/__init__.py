"""touchstack's own ROS 2 message types."""
