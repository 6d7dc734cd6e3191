# Commanded coil currents.

# stamp = time the command was computed.
std_msgs/Header header
# Coil currents [A], order (x1, x2, y1, y2, z1, z2, z3, z4) (paper eq. 6):
# x1, x2, y1, y2 horizontal (rectangular) coils, z1..z4 vertical (cylindrical) coils.
float64[8] current
# sample_index of the SensorReadings sample this command answers [1].
uint64 sample_index
