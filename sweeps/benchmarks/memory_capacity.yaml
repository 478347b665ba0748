# @package _global_
# Memory capacity (Jaeger 2001, GMD Report 152): i.i.d. u ~ U[-0.8, 0.8], one readout output
# per delay k = 1..100, MC = sum of r^2(u(n-k), y_k(n)) over the test part (MC <= N).
# Spectral radius x input scaling x 2 leak rates x N = 50, 100, 4 reservoirs = 288 networks.
defaults:
  - override /task: series
sweep_name: benchmarks/memory_capacity
task:
  source: memory
  normalisation: none
  washout: 200
  train: 3000
  test: 1000
  length: 4200
  memory:
    max_delay: 100
grid:
  spectral_radius: [0.5, 0.7, 0.8, 0.9, 0.95, 1.0]
  leak_rate: [0.5, 1.0]
  input_scaling: [0.01, 0.1, 1.0]
  connectivity: [0.2]
  feedback_range: [0.0]
  n_units: [50, 100]
  ridge: [1.0e-9]
  replicates: 4
esn:
  readout: ridge
