"""Weiss Robotics DSACON32m tactile sensor controller (SCHUNK SDH, seed 003's hand): codec, driver."""
