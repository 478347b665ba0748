# @package _global_
# Multiple superimposed oscillators (MSO5: sin(0.2 n) + sin(0.311 n) + ... + sin(0.63 n)):
# one-step forecasting and a 300-step free run. Washout 100, 1,500 train, 400 test.
# Spectral radius x leak rate x 2 sizes x 4 reservoirs = 96 networks.
defaults:
  - override /task: series
sweep_name: benchmarks/mso
task:
  source: mso
  objective: forecast
  free_run: 300
  washout: 100
  train: 1500
  test: 400
  length: 2001
  mso:
    count: 5
grid:
  spectral_radius: [0.6, 0.9, 1.0, 1.2]
  leak_rate: [0.5, 0.8, 1.0]
  input_scaling: [0.5]
  connectivity: [0.1]
  feedback_range: [0.0]
  n_units: [100, 200]
  ridge: [1.0e-9]
  replicates: 4
esn:
  readout: ridge
