"""Intel RealSense D435 through pyrealsense2: a device, a recorded file, or the rig's emulated camera."""
