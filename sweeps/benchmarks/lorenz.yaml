# @package _global_
# Lorenz-63 (sigma 10, rho 28, beta 8/3; RK4, a sample every 0.02 time units): one-step
# forecasting of (x, y, z) and a 500-step free run scored in Lyapunov times (largest
# exponent 0.906: one Lyapunov time = 55 samples). Washout 200, 3,000 train, 800 test.
# Spectral radius x input scaling x 2 sizes x 4 reservoirs = 96 networks.
defaults:
  - override /task: series
sweep_name: benchmarks/lorenz
task:
  source: lorenz
  objective: forecast
  free_run: 500
  washout: 200
  train: 3000
  test: 800
  length: 4001
grid:
  spectral_radius: [0.2, 0.5, 0.8, 1.1]
  leak_rate: [1.0]
  input_scaling: [0.1, 0.3, 1.0]
  connectivity: [0.05]
  feedback_range: [0.0]
  n_units: [200, 300]
  ridge: [1.0e-8]
  replicates: 4
esn:
  readout: ridge
