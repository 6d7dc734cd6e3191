# Tune the ASMC's Y gains for the worst-case Y sine error over mass -15..+30 %, k_u +-20 % and
# a sensor delay of 0-2 ms. `positioner tune` on this file writes tuned_params.yaml.
name: tune_y_sine
seed: 3
runs: 8
experiments:
  y_sine: {duration_s: 4.0, settle_s: 1.0}
controllers: [asmc]
random:
  mass_scale: {distribution: uniform, low: 0.85, high: 1.3}
  k_u_scale: {distribution: uniform, low: 0.8, high: 1.2}
  delay_s: {distribution: choice, values: [0.0, 0.001, 0.002]}
tune:
  objective: {experiment: y_sine, metric: y_rms_err_m, statistic: worst}
  trials: 20
  seed: 0
  search:
    gain.lambda_gain.y: {low: 5.0, high: 80.0, log: true}
    gain.k_gain.y: {low: 5.0, high: 80.0, log: true}
    gain.gamma_wc.y: {low: 100.0, high: 3000.0, log: true}
