# Calibration of the simulated DAQ (backend `sim`). Used by CI and by default with the sim
# backend. It is deliberately lab-like (different gains/offsets per channel, one polynomial
# sensor, amplifier offsets) so the whole volts <-> SI path is exercised exactly as on the lab PC.
# Format: see positioner_driver/calibration.py and docs/driver.md.
schema_version: 1
device: SimDev1
sensors:
  voltage_range_v: [-10.0, 10.0]
  terminal_config: differential
  # Optical sensors: 0..10 V over 2..18 mm (electronics span); the stage's valid measuring range
  # (sensors.range_m of the stage description) lies inside it. A lost target drives the output
  # to the rail (10 V -> 18 mm), which the driver flags OUT_OF_RANGE.
  channels:
    - {name: s1, channel: ai0, gain_m_per_v: 1.6e-3, offset_m: 2.0e-3}
    - {name: s2, channel: ai1, gain_m_per_v: 1.61e-3, offset_m: 1.98e-3}
    - {name: s3, channel: ai2, gain_m_per_v: 1.59e-3, offset_m: 2.01e-3}
    - {name: s4, channel: ai3, polynomial_m: [2.0e-3, 1.6e-3, 5.0e-6]}
    - {name: s5, channel: ai4, gain_m_per_v: 1.6e-3, offset_m: 2.02e-3}
    - {name: s6, channel: ai5, gain_m_per_v: 1.605e-3, offset_m: 1.99e-3}
coils:
  voltage_range_v: [-10.0, 10.0]
  # Transconductance amplifiers: 10 V per A (+-0.5 A current limit = +-5 V), small offsets.
  channels:
    - {name: x1, channel: ao0, gain_v_per_a: 10.0, offset_v: 0.002}
    - {name: x2, channel: ao1, gain_v_per_a: 10.0, offset_v: -0.001}
    - {name: y1, channel: ao2, gain_v_per_a: 10.1, offset_v: 0.0}
    - {name: y2, channel: ao3, gain_v_per_a: 9.9, offset_v: 0.001}
    - {name: z1, channel: ao4, gain_v_per_a: 10.0, offset_v: 0.0}
    - {name: z2, channel: ao5, gain_v_per_a: 10.05, offset_v: -0.002}
    - {name: z3, channel: ao6, gain_v_per_a: 9.95, offset_v: 0.0}
    - {name: z4, channel: ao7, gain_v_per_a: 10.0, offset_v: 0.001}
