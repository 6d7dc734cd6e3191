# positioner_driver/driver: DAQ + safety (lifecycle node). Every parameter:
# positioner_driver/parameters.py (docs/parameters.md). Lab PC: backend nidaqmx and the lab
# calibration file.
driver:
  ros__parameters:
    backend: sim              # sim | nidaqmx
    rate_hz: 1000.0           # sample clock [Hz]
    calibration_file: ''      # '' = shipped config/calibration_sim.yaml (sim backend only)
    autostart: false          # configure + activate (arm) at start-up; the runner sets true
    arm_when_steady_s: 0.0    # arm once commands were steady this long [s]; 0 = at once
    watchdog_periods: 20      # periods without a fresh command before landing [1]
    true_state_decimation: 1  # sim backend: /positioner/sim/true_state every N samples
