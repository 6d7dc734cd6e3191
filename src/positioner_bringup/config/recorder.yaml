# positioner_bringup/recorder: rosbag2 MCAP recording of the run. The runner sets output,
# description and custom_data (the run's parameters) per run. Every parameter:
# positioner_bringup/parameters.py (RECORDER_PARAMETERS; docs/parameters.md).
recorder:
  ros__parameters:
    topics:
      - /positioner/sensors
      - /positioner/state
      - /positioner/setpoint
      - /positioner/coil_currents
      - /positioner/controller/status
      - /positioner/sim/true_state
      - /positioner/driver/status
      - /diagnostics
    compression: none         # none | zstd
    discovery_period_s: 0.1   # re-check for topics that appear late [s] (wall clock)
    flush_period_s: 0.25      # bag flush period [s]
