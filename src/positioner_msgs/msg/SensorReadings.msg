# Raw readings of the six optical distance sensors, one sample.
#
# Sensor order: s1, s2, s3, s4, s5, s6 exactly as listed under `sensors` in
# positioner_description/data/stage.yaml (the stage description is the source of truth for
# mount positions and measuring directions). All values SI.

# Per-sensor status codes (field `status`).
uint8 STATUS_OK=0
uint8 STATUS_OUT_OF_RANGE=1
uint8 STATUS_STALE=2
uint8 STATUS_DROPOUT=3
uint8 STATUS_FAULT=4

# stamp = acquisition time of the sample [s since epoch, or sim time]; frame_id = 'stator'.
std_msgs/Header header
# Measured distance of sensors s1..s6 [m]. Undefined (may be NaN) where status != STATUS_OK.
float64[6] distance
# Status of sensors s1..s6, one of the STATUS_* constants above.
uint8[6] status
# Monotonic index of this sample from the acquisition source [1]; gaps mean lost samples.
uint64 sample_index
