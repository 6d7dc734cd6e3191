# Estimated (or, on /positioner/sim/true_state, true) platen state.
#
# Vector order everywhere: (x, y, z, psi, phi, theta); x, y, z translations [m] of the platen
# frame in the stator frame; psi, phi, theta rotations [rad] about x, y, z (paper's naming).

# stamp = acquisition time of the sensor sample this state was computed from.
std_msgs/Header header
# Pose (x, y, z [m], psi, phi, theta [rad]).
float64[6] pose
# Velocity (vx, vy, vz [m/s], d psi, d phi, d theta [rad/s]), same order as pose.
float64[6] velocity
# RMS residual of the sensor-to-pose fit [m]; 0 for the true state.
float64 fit_residual
# False if the pose could not be determined (too few valid sensors, diverged fit, ...).
bool valid
# sample_index of the SensorReadings this state was computed from [1].
uint64 sample_index
# Status of sensors s1..s6 used for this estimate (SensorReadings.STATUS_* codes).
uint8[6] sensor_status
