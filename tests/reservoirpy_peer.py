"""The same input-driven ESN in ReservoirPy 0.4, for the cross-check and the benchmark.

The two libraries' conventions side by side (ReservoirPy's initialisers chosen to draw the
distributions esnsweep draws):

| | esnsweep (task=series) | ReservoirPy 0.4 |
|---|---|---|
| reservoir W | entries kept with probability ``connectivity``, U[-1, 1), scaled to the spectral radius | ``Reservoir(W=mat_gen.uniform(low=-1, high=1), rc_connectivity=c, sr=...)``: a fixed count of entries, uniform, scaled to ``sr`` by its eigenvalues |
| input W_in | dense, ``input_scaling`` x U[-1, 1) | ``Win=mat_gen.uniform(low=-1, high=1), input_connectivity=1.0, input_scaling=...`` (its default: Bernoulli, 10 % connected) |
| bias | ``grid.input_bias`` x U[-1, 1), 0 = none | ``bias=0.0`` |
| update | x(n) = (1 - a) x(n-1) + a tanh(W x(n-1) + W_in u(n) + b) | the same, ``lr`` = a |
| washout | ``task.washout`` steps run, not read | ``fit(..., warmup=washout)`` |
| readout | ridge on centred states, intercept not penalised (``task.readout_bias``) | ``Ridge(ridge=beta)``, ``fit_bias=True``: the same centred solve |
| test | continues from the training state | ``run`` continues from the state ``fit`` left |
| NRMSE | sqrt(MSE / var(target)) | computed here the same way (ReservoirPy's own ``nrmse`` divides by max - min by default) |
"""

from __future__ import annotations

import numpy as np

from esnsweep.core.taskdata import TEST, TRAIN, WASHOUT


def split(data):
    """(inputs, targets, washout, train, test) of a single-series SequenceData, in steps."""
    role = data.role[0, 1:]
    x, y = data.inputs[0, 1:], data.targets[0, 1:]
    washout = int(np.argmax(role != WASHOUT))
    return x, y, washout, int((role == TRAIN).sum()), int((role == TEST).sum())


def nrmse(pred, target) -> float:
    return float(np.sqrt(np.mean(np.mean((pred - target) ** 2, axis=0) / np.var(target, axis=0))))


def reservoirpy_nrmse(data, units: int, leak_rate: float, spectral_radius: float,
                      input_scaling: float, connectivity: float, ridge: float, seed: int) -> float:
    """Test NRMSE of one ReservoirPy ESN on the task's normalised series."""
    from reservoirpy import mat_gen
    from reservoirpy.nodes import Reservoir, Ridge

    x, y, w, n_train, n_test = split(data)
    reservoir = Reservoir(units, lr=leak_rate, sr=spectral_radius, input_scaling=input_scaling,
                          rc_connectivity=connectivity, input_connectivity=1.0,
                          W=mat_gen.uniform(low=-1, high=1), Win=mat_gen.uniform(low=-1, high=1),
                          bias=0.0, seed=seed)
    model = reservoir >> Ridge(ridge=ridge)
    model.fit(x[: w + n_train], y[: w + n_train], warmup=w)
    pred = model.run(x[w + n_train : w + n_train + n_test])
    return nrmse(np.asarray(pred), y[w + n_train : w + n_train + n_test])
