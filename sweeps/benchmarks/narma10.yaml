# @package _global_
# NARMA10 (Atiya & Parlos 2000): u ~ U[0, 0.5] -> y(t+1), 4,000 steps (washout 200, 3,000
# train, 800 test). The axes the field sweeps for it: spectral radius x leak rate x input
# scaling x size, ridge readout; 4 x 3 x 3 x 3 sizes x 3 reservoirs = 324 networks.
defaults:
  - override /task: series
sweep_name: benchmarks/narma10
task:
  source: narma
  washout: 200
  train: 3000
  test: 800
  length: 4000
grid:
  spectral_radius: [0.7, 0.9, 1.0, 1.1]
  leak_rate: [0.3, 0.6, 1.0]
  input_scaling: [0.2, 0.5, 1.0]
  connectivity: [0.1]
  feedback_range: [0.0]
  n_units: [50, 100, 200]
  ridge: [1.0e-6]
  replicates: 3
esn:
  readout: ridge
