"""Gamepad teleoperation of a Franka FR3 (the paper's Xbox mapping) and the 20 Hz ROS 2 MCAP recorder."""
