"""esnsweep's data task against ReservoirPy 0.4 on the same normalised series: NARMA10 and
one-step Mackey-Glass forecasting at three cells (N = 100, ridge 1e-6), 30 random reservoirs
per cell and library. The test NRMSE agrees in distribution: each library's median lies in
the other's bootstrap 95 % interval, and a Mann-Whitney U test does not reject (alpha 0.05).
The conventions of the two, side by side: tests/reservoirpy_peer.py."""

import numpy as np
import pytest
from scipy import stats

import esnsweep
from esnsweep.runtime import config
from esnsweep.studies.series import task as task_mod

pytest.importorskip("reservoirpy")
from reservoirpy_peer import reservoirpy_nrmse  # noqa: E402

REPLICATES = 30
TASKS = {
    "narma10": {"source": "narma", "washout": 100, "train": 1500, "test": 500,
                "length": 2100},
    "mackey_glass": {"source": "mackey_glass", "objective": "forecast", "washout": 100,
                     "train": 1500, "test": 500, "length": 2101},
}
CELLS = [  # (leak rate, spectral radius, input scaling)
    (0.3, 0.9, 0.5),
    (1.0, 0.9, 0.5),
    (1.0, 1.2, 0.2),
]


def _median_interval(values, rng, resamples=2000):
    boot = rng.choice(values, (resamples, len(values)), replace=True)
    return np.quantile(np.median(boot, axis=1), [0.025, 0.975])


def both_nrmse(name: str, lr: float, sr: float, scale: float):
    """esnsweep's and ReservoirPy's test NRMSE of ``REPLICATES`` networks of one cell of one
    task. Each test computes its own cell, so the suite's workers do not each compute all."""
    task = TASKS[name]
    cfg = config.validate(config.compose(["sweep=series", *(
        f"task.{k}={v}" for k, v in task.items())]))
    data = task_mod.build(cfg.task, 0)
    rows = esnsweep.sweep(source=task["source"], task=task, grid={
        "n_units": [100], "leak_rate": [lr], "spectral_radius": [sr],
        "input_scaling": [scale], "connectivity": [0.1], "ridge": [1e-6],
        "input_bias": [0.0],
        "replicates": REPLICATES})
    ours = rows["nrmse"].to_numpy()
    theirs = np.array([reservoirpy_nrmse(data, 100, lr, sr, scale, 0.1, 1e-6, seed)
                       for seed in range(REPLICATES)])
    return ours, theirs


@pytest.mark.parametrize("task", list(TASKS))
@pytest.mark.parametrize("cell", CELLS)
def test_test_nrmse_agrees_with_reservoirpy_in_distribution(task, cell):
    ours, theirs = both_nrmse(task, *cell)
    assert np.isfinite(ours).all() and np.isfinite(theirs).all()
    rng = np.random.default_rng(0)
    lo, hi = _median_interval(theirs, rng)
    assert lo <= np.median(ours) <= hi, (np.median(ours), lo, hi)
    lo, hi = _median_interval(ours, rng)
    assert lo <= np.median(theirs) <= hi, (np.median(theirs), lo, hi)
    assert stats.mannwhitneyu(ours, theirs).pvalue > 0.05
