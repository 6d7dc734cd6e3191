# Desired platen trajectory point. Order for all vectors: (x, y, z, psi, phi, theta).

# stamp = time at which this setpoint applies.
std_msgs/Header header
# Desired pose (x, y, z [m], psi, phi, theta [rad]).
float64[6] pose
# Desired velocity ([m/s] x3, [rad/s] x3).
float64[6] velocity
# Desired acceleration ([m/s^2] x3, [rad/s^2] x3).
float64[6] acceleration
