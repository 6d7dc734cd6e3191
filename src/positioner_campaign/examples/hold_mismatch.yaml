# Robustness of the hold at the operating pose: plant mismatch, sensor noise and delay drawn at
# random, ASMC against the PID baseline. `positioner campaign` on this file: 2 x 100 runs.
name: hold_mismatch
seed: 1
runs: 100
experiments:
  hold: {duration_s: 5.0, settle_s: 2.0}
controllers: [asmc, pid]
random:
  mass_scale: {distribution: uniform, low: 0.85, high: 1.3}
  damping_scale: {distribution: uniform, low: 0.5, high: 2.0}
  k_u_scale: {distribution: uniform, low: 0.8, high: 1.2}
  noise_rms_m: {distribution: loguniform, low: 1.0e-8, high: 1.0e-6}
  delay_s: {distribution: choice, values: [0.0, 0.001, 0.002]}
