# Controller internals, one per control step. Vector orders:
#   6-vectors: (x, y, z, psi, phi, theta); wrench: (fx, fy, fz, tau_psi, tau_phi, tau_theta);
#   8-vectors: coils (x1, x2, y1, y2, z1, z2, z3, z4) (paper eq. 6).

std_msgs/Header header
# sample_index of the SensorReadings sample this step answers [1].
uint64 sample_index
# Active control law: 'asmc' | 'smc' | 'pid' | 'pid_aw' | 'lqg'.
string controller
# Tracking error pose - setpoint ([m] x3, [rad] x3).
float64[6] tracking_error
# Sliding surface s (paper eq. 17) ([m/s] x3, [rad/s] x3).
float64[6] sliding_surface
# Commanded generalized force (fx, fy, fz [N], tau_psi, tau_phi, tau_theta [N m]).
float64[6] wrench_command
# Virtual control U (paper eq. 10) [A].
float64[6] virtual_control
# True if any coil current was limited.
bool saturated
# Per-coil saturation flags, coil order as above.
bool[8] coil_saturated
# Common scale factor applied to the current vector to respect limits [1]; 1 = unsaturated.
float64 saturation_scale
# Frobenius norms of the adaptive estimates A_hat, Bd_hat, Bu_hat, Wc_hat (paper eq. 24) [1].
float64 norm_a_hat
float64 norm_bd_hat
float64 norm_bu_hat
float64 norm_wc_hat
# True while adaptation is frozen (SetBool service or automatic freeze).
bool adaptation_frozen
# Total resistive coil power sum(R_i * i_i^2) [W].
float64 coil_power
# True if the incoming setpoint was clamped to the allowed workspace.
bool setpoint_clamped
# Coils the allocation leaves out (paper eq. 6, 9 re-solved over the others): reported failed
# by the driver's current read-back, found making no force by the controller's force test
# (parameter coil_force_check), or listed in the excluded_coils parameter; coil order as
# above [1].
bool[8] coil_excluded
# Why coils are excluded, or why the stage must land (a DOF without actuation); '' while all
# eight coils are in use.
string coil_reason
