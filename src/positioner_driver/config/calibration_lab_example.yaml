# EXAMPLE calibration for the lab PC (backend `nidaqmx`). Copy it, measure, fill in your values,
# and pass the copy with `-p calibration_file:=/path/to/calibration_lab.yaml`.
# Every number below is a placeholder of the right order of magnitude, NOT a measurement.
#
# How to measure (docs/driver.md, "Calibration"):
#   sensors: place gauge blocks (or move the platen on a micrometre stage) at >= 5 known
#            distances across the range, record the mean AI voltage of each sensor, fit
#            d = offset_m + gain_m_per_v * v (or a polynomial d = c0 + c1 v + c2 v^2 ...).
#   coils:   command known voltages with the platen removed, measure the coil current with a
#            calibrated shunt / clamp meter, fit v = offset_v + gain_v_per_a * i.
#   current monitors (optional): in the same runs, record each amplifier's current-monitor
#            voltage against the measured current, fit i = offset_a + scale_a_per_v * v.
schema_version: 1
# Channels written without a '/' get this device prefix (NI MAX device name).
device: Dev1
sensors:
  # AI range configured on the DAQ task [V]; must contain the sensors' whole output span.
  voltage_range_v: [-10.0, 10.0]
  # Wiring of the sensor outputs: differential | rse | nrse | pseudo_differential | default
  terminal_config: differential
  # s1..s6 in the order of the stage description (positioner_description/data/stage.yaml):
  # s1..s3 vertical (beam -z), s4, s5 along +x, s6 along +y.
  channels:
    - {name: s1, channel: ai0, gain_m_per_v: 1.6e-3, offset_m: 2.0e-3}
    - {name: s2, channel: ai1, gain_m_per_v: 1.6e-3, offset_m: 2.0e-3}
    - {name: s3, channel: ai2, gain_m_per_v: 1.6e-3, offset_m: 2.0e-3}
    - {name: s4, channel: ai3, gain_m_per_v: 1.6e-3, offset_m: 2.0e-3}
    - {name: s5, channel: ai4, gain_m_per_v: 1.6e-3, offset_m: 2.0e-3}
    # a sensor with a measurable non-linearity: d = c0 + c1 v + c2 v^2 [m, m/V, m/V^2]
    - {name: s6, channel: ai5, polynomial_m: [2.0e-3, 1.6e-3, 2.0e-6]}
coils:
  # AO range configured on the DAQ task [V]; the stage's coil current limit must map inside it.
  voltage_range_v: [-10.0, 10.0]
  # x1 x2 y1 y2 z1 z2 z3 z4 (paper eq. 6). A channel with a '/' names its device explicitly,
  # e.g. when the AO channels are split over two cards.
  channels:
    - {name: x1, channel: ao0, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: x2, channel: ao1, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: y1, channel: ao2, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: y2, channel: ao3, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: z1, channel: Dev2/ao0, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: z2, channel: Dev2/ao1, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: z3, channel: Dev2/ao2, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: z4, channel: Dev2/ao3, gain_v_per_a: 10.0, offset_v: 0.0}
# Optional: the amplifiers' current-monitor outputs, read in the sensors' AI task (same sample,
# same terminal configuration), so the driver reads the coil currents back and flags an open
# coil (docs/driver.md, safety rule 11). All eight coils or none (delete the section: no
# read-back); no channel may be a sensor's. x1 x2 y1 y2 z1 z2 z3 z4.
current_monitors:
  # AI range of these channels [V] (default: the sensors' range).
  voltage_range_v: [-10.0, 10.0]
  channels:
    - {name: x1, channel: ai8, scale_a_per_v: 0.1, offset_a: 0.0}
    - {name: x2, channel: ai9, scale_a_per_v: 0.1, offset_a: 0.0}
    - {name: y1, channel: ai10, scale_a_per_v: 0.1, offset_a: 0.0}
    - {name: y2, channel: ai11, scale_a_per_v: 0.1, offset_a: 0.0}
    - {name: z1, channel: ai12, scale_a_per_v: 0.1, offset_a: 0.0}
    - {name: z2, channel: ai13, scale_a_per_v: 0.1, offset_a: 0.0}
    - {name: z3, channel: ai14, scale_a_per_v: 0.1, offset_a: 0.0}
    - {name: z4, channel: ai15, scale_a_per_v: 0.1, offset_a: 0.0}
# Optional: the amplifiers' fault outputs (over-temperature, over-current, output disabled)
# on digital inputs, read each sample; an asserted line flags its coil failed at once, as an
# open coil (safety rule 11). All eight coils or none; a line without a device names the
# `device` above's (port0/line0 -> Dev1/port0/line0). x1 x2 y1 y2 z1 z2 z3 z4.
fault_lines:
  # The level of an asserted fault line: low (e.g. open-collector outputs, pulled up) | high.
  active_level: low
  channels:
    - {name: x1, line: port0/line0}
    - {name: x2, line: port0/line1}
    - {name: y1, line: port0/line2}
    - {name: y2, line: port0/line3}
    - {name: z1, line: port0/line4}
    - {name: z2, line: port0/line5}
    - {name: z3, line: port0/line6}
    - {name: z4, line: port0/line7}
