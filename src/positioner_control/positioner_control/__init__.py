"""Pose estimation and controllers (adaptive sliding mode, SMC, PID) of the positioner."""
