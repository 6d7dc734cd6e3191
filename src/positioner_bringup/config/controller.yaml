# positioner_control/controller: ASMC (eq. 17-24) + allocation (eq. 9). Every parameter, its
# unit and range: positioner_control/parameters.py (CONTROLLER_PARAMETERS; docs/parameters.md;
# defaults are the tuned gains).
# Shared by the runner and the launch files. The runner sets `controller` from --controller.
controller:
  ros__parameters:
    controller: asmc          # asmc | smc | pid | pid_aw | lqg
    dt_s: 0.001               # control period of the adaptive laws / PID [s]
