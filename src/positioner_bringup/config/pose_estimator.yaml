# positioner_control/pose_estimator: sensors -> pose, velocity (exact inverse of the sensor
# model, Gauss-Newton). Shared by the runner and the launch files. SI units. Every parameter:
# positioner_control/parameters.py (POSE_ESTIMATOR_PARAMETERS; docs/parameters.md).
pose_estimator:
  ros__parameters:
    use_sim_time: false       # the runner sets true in lockstep
