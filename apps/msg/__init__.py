"""ROS 2 interface definitions (.msg) shipped with touchstack, one folder per ROS package.

``tactile_msgs`` restates ubi-agni/tactile_toolbox's message definitions (field for field, ROS 2 spelling), so its RViz
plugins display our tactile arrays. ``touchstack_msgs`` holds the types no standard package covers.
touchstack.apps.messages registers every file here in its typestore.
"""
