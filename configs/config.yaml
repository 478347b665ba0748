# esnsweep base configuration. A sweep file in sweeps/ (selected with sweep=NAME) overrides
# these values; every key can be overridden on the command line, e.g.
#   esnsweep sweep=motor_primitives/set2 grid.n_units='[10,15]' grid.replicates=5
# The keys and their types are the schema in esnsweep/schema.py: unknown keys and values of
# the wrong type are refused. See README.md for the meaning of each key.
defaults:
  - esnsweep_schema
  - _self_
  - task: motor_primitives   # configs/task/: motor_primitives | sine | navigation | series
  - sweep: demo
  - search: none             # configs/search/: none | optuna (a batched Optuna search)
  # -m/--multirun compiles the sweep of grid axes into one batched job (esnsweep's sweeper);
  # hydra/sweeper=basic gives Hydra's one job per combination.
  - override hydra/sweeper: esnsweep

# Set by the sweep file; names the default output folders results/<sweep_name>/ and
# reports/<sweep_name>/.
sweep_name: demo
# Root seed: network i draws its weights from fold_in(fold_in(PRNGKey(seed), pairing), stream).
seed: 0

grid:
  # The swept axes: a list of values (each a grid axis), one value, or for a sampled design a
  # range {low, high, log}. Spectral radius the raw reservoir is scaled to.
  spectral_radius: [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
  connectivity: [0.9]     # probability that a recurrent weight is non-zero
  # Output-feedback weights W_fb ~ U[-r, r] (0 = no feedback: an input-driven ESN).
  feedback_range: [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09]
  n_units: [20]           # reservoir units N
  # Input weights U[-s, s] (tasks with an input; the motor task has none).
  input_scaling: [0.0]
  # Uniform state noise on [-level/2, level/2] during washout and sampling only.
  noise_level: [0.0]
  # Leaky integration x(n) = (1 - a) x(n-1) + a tanh(...); 1 = no leak (the papers' ESN).
  leak_rate: [1.0]
  # Ridge (Tikhonov) regularisation beta of the readout; needs esn.readout=ridge and > 0.
  ridge: [0.0]
  # A constant input of this scale through its own U[-1, 1] weights; 0 = none.
  input_bias: [0.0]
  # Networks per grid cell.
  replicates: 20
  # independent: every network its own random reservoir (the paper).
  # common: networks that differ only in spectral_radius / feedback_range / input_scaling /
  #         noise_level share their raw reservoir, feedback and input matrices (common
  #         random numbers, docs/science/esn.md §1.2).
  pairing: independent
  # grid: every combination of the axes' values. sobol | lhs | random: grid.samples points
  # drawn (seeded by seed) from the axes given as ranges, e.g.
  #   grid.spectral_radius='{low: 0.1, high: 1.5}' grid.feedback_range='{low: 1e-15, high: 1, log: true}'
  # (an axis given as a list takes each of its values equally often); each point is
  # grid.replicates networks.
  design: grid
  samples: null
  # Added to every network's random stream (esnsweep-best's rerun lines use it to rebuild one
  # network of a larger sweep alone); 0 = the streams as numbered.
  stream_offset: 0

esn:
  # Steps whose states are discarded, then the steps that train the readout (teacher forced),
  # then the steps that test it (the motor and sine tasks; the data task has its own split).
  washout: 100
  sampling: 1000  # the training (sampling) steps
  test: 300
  # pinv (Moore-Penrose, MATLAB tolerance) | ridge (the swept grid.ridge, > 0)
  readout: pinv
  # false: no recurrent weights (W = 0), the navigation paper's "ESN without recurrences".
  recurrent: true
  # float64 | float32 (float32 dynamics, readout always solved in float64)
  dtype: float64
  # Spectral radius: 10 Gelfand squarings + Rayleigh-Ritz; a matrix whose Ritz pairs do not
  # converge goes on squaring up to this many times and takes Gelfand's value (2^m-th root).
  # Above 256 padded units: restarted Arnoldi on the matrix as stored (this key unused).
  spectral_squarings: 32
  # Redraws of a nilpotent (spectral radius < 1e-10) reservoir before it is marked degenerate.
  max_redraws: 100
  # The reservoir matrix in the loops: dense | sparse (each row's non-zeros in a fixed width
  # that at most 1 network in 10,000 outgrows; that one runs dense) | auto: sparse where
  # reading the non-zeros costs less than the dense rows (README "Sparse reservoirs").
  # Results agree to rounding.
  matrix: auto
  # The ridge readout's choice among the swept grid.ridge values (a data task's regression):
  # none | validation: every row also scores its ridge value on the last
  # validation_fraction of the training steps with a readout fitted on the others
  # (validation_nrmse), and ridge_chosen marks each network's value of least validation
  # NRMSE, the per-network choice made without looking at the test steps.
  ridge_select: none
  validation_fraction: 0.2

# Results folder; null means results/<sweep_name>/ under the current directory, followed by
# ",<key>=<value>,..." for every override that changes the results (seed, task.*, grid.*,
# esn.*), so that distinct runs get distinct folders.
output_dir: null
# Start afresh: remove the results folder's parts (of this or another sweep) and recompute.
overwrite: false
# Print the number of networks per reservoir size and in total, then exit.
dry_run: false
# Compute only shard i of n ("i/n"), e.g. 0/4; shards of one sweep share one folder.
shard: 0/1
# Upper bound on the engine's working memory (MiB); chunk sizes are derived from it.
memory_budget_mb: 2048
# Processes computing the sweep in parallel, each taking the next piece of it when done with
# one: auto = one per GPU where there are GPUs, else one per CPU core this process may use
# (at most 8; XLA runs these small programs on one core each).
workers: auto
# Networks per device call, rounded up to whole micro-batches (the micro-batch is fixed per
# reservoir size, so this never changes results); null = one micro-batch per call.
batch_size: null
# Networks per result part file at most (the unit of crash-safe writing and resume; with
# several workers a job's last parts are smaller, so that the workers finish together).
chunk_size: 2048
# Progress bar on stderr.
progress: true
# Render the HTML + PNG report after the sweep.
report: true
# Report folder; null means reports/<sweep_name>/ followed by the results folder's suffix.
report_dir: null

hydra:
  job:
    name: esnsweep
    chdir: false
  # A run's Hydra record (.hydra/: config.yaml, hydra.yaml, overrides.yaml, esnsweep.log)
  # lands in its results folder's record, the sibling <results folder>.esnsweep/ (the
  # results folder holds only parquet parts); a multirun's in
  # multirun/<date>/<time>/<job number>/. hydra.run.dir moves Hydra's record, not the results.
  run:
    dir: ${esnsweep_record_dir:}
  hydra_logging:
    # Hydra's own messages at INFO; JAX's start-up notes only as warnings.
    loggers:
      jax:
        level: WARNING
  job_logging:
    # esnsweep's own messages at INFO; other libraries (JAX, matplotlib) only warnings.
    root:
      level: WARNING
    loggers:
      esnsweep:
        level: INFO
    formatters:
      plain:
        format: "%(message)s"
    handlers:
      console:
        formatter: plain
      file:
        # Inside .hydra/ of the run's record: a results folder stays a clean parquet dataset.
        filename: ${hydra.runtime.output_dir}/.hydra/${hydra.job.name}.log
        delay: true  # opened at the first message, once Hydra has created .hydra/
  callbacks:
    esnsweep_checks:
      _target_: esnsweep.app.hydra_app.Checks
  help:
    app_name: esnsweep
    template: ${esnsweep_help:}
