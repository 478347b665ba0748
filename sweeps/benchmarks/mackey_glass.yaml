# @package _global_
# Mackey-Glass, tau = 17 (Jaeger, GMD Report 148, sec. 6.3; Jaeger & Haas 2004): one-step
# forecasting over 4,001 samples (one per time unit; washout 200, 2,800 train, 1,000 test)
# and a 300-step free run from the end of training. Spectral radius x leak rate x input
# scaling x 2 sizes x 5 reservoirs = 240 networks.
defaults:
  - override /task: series
sweep_name: benchmarks/mackey_glass
task:
  source: mackey_glass
  objective: forecast
  free_run: 300
  washout: 200
  train: 2800
  test: 1000
  length: 4001
grid:
  spectral_radius: [0.8, 0.95, 1.1, 1.25]
  leak_rate: [0.3, 0.6, 1.0]
  input_scaling: [0.3, 1.0]
  connectivity: [0.1]
  feedback_range: [0.0]
  n_units: [100, 200]
  ridge: [1.0e-7]
  replicates: 5
esn:
  readout: ridge
