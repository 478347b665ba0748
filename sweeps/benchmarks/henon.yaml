# @package _global_
# The Henon map (a 1.4, b 0.3; Lyapunov exponent 0.419 per step): one-step forecasting of
# (x, y) and a 50-step free run. Washout 100, 2,000 train, 500 test. Spectral radius x input
# scaling x 2 sizes x 4 reservoirs = 96 networks.
defaults:
  - override /task: series
sweep_name: benchmarks/henon
task:
  source: henon
  objective: forecast
  free_run: 50
  washout: 100
  train: 2000
  test: 500
  length: 2601
grid:
  spectral_radius: [0.1, 0.4, 0.8, 1.1]
  leak_rate: [1.0]
  input_scaling: [0.3, 1.0, 3.0]
  connectivity: [0.1]
  feedback_range: [0.0]
  n_units: [100, 200]
  ridge: [1.0e-9]
  replicates: 4
esn:
  readout: ridge
