# Coil driver / DAQ status, published periodically.

# Driver states (field `state`).
uint8 UNCONFIGURED=0
uint8 DISARMED=1
uint8 ARMED=2
uint8 LANDING=3
uint8 FAULT=4

std_msgs/Header header
# One of the state constants above.
uint8 state
# Human-readable reason for FAULT (empty otherwise).
string fault_reason
# Mean and maximum loop period over the last reporting window [s].
float64 period_mean
float64 period_max
# Maximum lateness of a loop iteration versus its deadline over the window [s].
float64 lateness_max
# Loop overruns since start [1].
uint64 overruns
# Commands rejected (stale, out of limits, not armed) since start [1].
uint64 rejected_commands
# Age of the most recent applied CoilCurrents command [s].
float64 command_age
# Total resistive coil power [W].
float64 coil_power
# Coils the current read-back found open (a coil that stopped carrying its command), coil order
# (x1, x2, y1, y2, z1, z2, z3, z4); all false where the DAQ reads no currents back [1].
bool[8] coil_failed
# Which coils failed and when, and 'landing' when they leave an axis without actuation; ''
# while none failed.
string coil_reason
