# Tune the ASMC's Y gains for the worst-case Y sine error on the lab plant (actuation delay,
# floor vibration, actuator noise, thermal drift) over mass -15..+30 %, k_u +-20 % and an
# actuation delay of 0-2 ms. `positioner tune` on this file writes tuned_params.yaml.
# (A platen 30 % lighter than described floats off: the fluid carries ~95 % of its weight.)
name: tune_y_sine
seed: 3
plant_profile: lab
runs: 8
experiments:
  y_sine: {duration_s: 4.0, settle_s: 1.0}
controllers: [asmc]
random:
  mass_scale: {distribution: uniform, low: 0.85, high: 1.3}
  k_u_scale: {distribution: uniform, low: 0.8, high: 1.2}
  actuation_delay_s: {distribution: uniform, low: 0.0, high: 0.002}
tune:
  objective: {experiment: y_sine, metric: y_rms_err_m, statistic: worst}
  trials: 20
  seed: 0
  search:
    gain.lambda_gain.y: {low: 5.0, high: 80.0, log: true}
    gain.k_gain.y: {low: 5.0, high: 80.0, log: true}
    gain.gamma_wc.y: {low: 100.0, high: 3000.0, log: true}
