# Y sine tracking over a grid of plant mass and coil gain, 5 noise seeds per grid point.
name: y_sine_grid
seed: 2
runs: 5
experiments:
  y_sine: {duration_s: 4.0, settle_s: 1.0, amplitude_m: 1.0e-3, frequency_hz: 0.25}
controllers: [asmc]
grid:
  mass_scale: [0.85, 1.0, 1.15, 1.3]
  k_u_scale: [0.8, 1.0, 1.2]
fixed:
  noise_rms_m: 1.0e-7
