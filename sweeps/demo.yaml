# @package _global_
# A small but real sweep: task_rel figure eight, spectral radius x feedback range at N = 20,
# 7 x 4 cells x 10 networks = 280 networks (about a minute on 2 CPU cores, with compile).
sweep_name: demo
task:
  scheme: task_rel
grid:
  spectral_radius: [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  connectivity: [0.9]
  feedback_range: [1.0e-15, 0.01, 0.08, 1.0]
  n_units: [20]
  replicates: 10
