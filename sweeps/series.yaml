# @package _global_
# Your own series (task.data=PATH: .npy, .npz, .csv, .parquet; see docs/own-data.md): the
# input-driven ESN's usual axes, 4 x 3 x 2 x 2 cells x 5 reservoirs = 240 networks of 100
# units; the objective follows the data (forecast without targets, regress with them,
# classify with labels). The input bias is an axis: without one a tanh reservoir's states
# are odd functions of its input and cannot express an even target (a product, a square).
# e.g.
#   esnsweep sweep=series task.data=sensor.csv task.target_columns='[y]'
defaults:
  - override /task: series
sweep_name: series
grid:
  spectral_radius: [0.5, 0.8, 1.0, 1.2]
  leak_rate: [0.3, 0.6, 1.0]
  input_scaling: [0.5, 1.0]
  input_bias: [0.0, 0.5]
  connectivity: [0.1]
  feedback_range: [0.0]
  n_units: [100]
  ridge: [1.0e-6]
  replicates: 5
esn:
  readout: ridge
