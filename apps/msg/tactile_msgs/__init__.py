"""tactile_msgs from ubi-agni/tactile_toolbox (definitions restated for ROS 2)."""
