# No search: the grid (or sampled design) is the sweep. search=optuna picks its points instead.
name: none
