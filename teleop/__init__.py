"""Gamepad teleoperation and the 20 Hz MCAP recorder: not implemented yet (issue #5)."""
