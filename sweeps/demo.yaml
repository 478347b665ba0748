# @package _global_
# A small but real sweep (the README's main command): task_rel figure eight over spectral
# radius x feedback range x two reservoir sizes, 7 x 5 x 2 cells x 20 networks = 1,400
# networks, well under a minute on 2 CPU cores including compilation.
sweep_name: demo
task:
  scheme: task_rel
grid:
  spectral_radius: [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  connectivity: [0.9]
  feedback_range: [1.0e-15, 1.0e-5, 0.01, 0.08, 1.0]
  n_units: [12, 20]
  replicates: 20
