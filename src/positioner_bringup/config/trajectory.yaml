# positioner_control/trajectory: setpoints from a paper preset or a named profile.
# The runner sets preset / profile / params per run; the launch files take them as arguments.
# Every parameter: positioner_control/parameters.py (TRAJECTORY_PARAMETERS; docs/parameters.md).
trajectory:
  ros__parameters:
    rate_hz: 1000.0           # setpoint rate [Hz] (sim time: at most one per /clock tick)
    on_finish: hold           # hold | exit
    start_delay_s: 0.0        # first setpoint held this long before the profile starts [s]
