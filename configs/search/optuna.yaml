# Batched Optuna search over the grid's axes: an axis given as a range {low, high, log} is
# searched (integers for n_units), a list of several values is a categorical choice, one value
# stays fixed. Each round asks Optuna for `batch` trials and evaluates them (x grid.replicates
# networks) as one batched engine job. esnsweep --help and README.md explain the rest.
name: optuna
# Trials in all (each grid.replicates networks), and trials per round.
trials: 2048
batch: 256           # trials per round: one batched engine job each
# Any numeric metric column of the rows (nrmse, test_mse, train_nrmse, mse_<window>, the data
# task's accuracy, memory_capacity, r2, valid_steps, ...); a trial's value is its replicates'
# median, a network that is not ok counting as the worst.
objective: nrmse
# minimize | maximize | auto (maximize the metrics where higher is better: accuracy,
# memory_capacity, r2, valid_steps, valid_lyapunov_times; else minimize)
direction: auto
sampler: batch_tpe    # batch_tpe (a round at once) | tpe (Optuna's, constant liar) | cmaes | random | qmc
# A journal file's path or a database URL (sqlite:///x.db, postgresql://...); null = the journal
# <results folder>.esnsweep/optuna.journal (optuna-dashboard opens it).
storage: null
# null = esnsweep-<sweep_name>-<identity of the config>
study_name: null
