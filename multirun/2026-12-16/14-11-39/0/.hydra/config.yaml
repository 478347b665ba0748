sweep_name: demo
seed: 0
task:
  name: motor_primitives
  scheme: task_rel
  normalisation: default
  samples_per_loop: 20
  center:
  - 120.0
  - 120.0
  half_width: 50.0
  half_height: 25.0
  segment_lengths:
  - 100.0
  - 80.0
  - 60.0
  end_orientation: 0.0
  elbow: -1
grid:
  spectral_radius:
  - 0.5
  - 0.7
  - 0.9
  connectivity:
  - 0.9
  feedback_range:
  - 1.0e-15
  - 0.05
  - 1.0
  n_units:
  - 8
  - 16
  input_scaling:
  - 0.0
  noise_level:
  - 0.0
  replicates: 4
  pairing: independent
esn:
  washout: 20
  sampling: 200
  test: 60
  readout: pinv
  recurrent: true
  ridge: 0.0
  dtype: float64
  spectral_squarings: 32
  max_redraws: 100
output_dir: out
overwrite: false
dry_run: false
shard: 0/2
memory_budget_mb: 2048.0
workers: 1
batch_size: null
chunk_size: 6
progress: false
report: false
report_dir: null
