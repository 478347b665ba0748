"""Rebuild the exact network of a result row as plain NumPy float64 arrays.

A row carries every parameter and the seed/stream of its network, so nothing else (not the
config, not the other rows) is needed. The weights are regenerated with the same JAX code
at the same padded size the engine used (the ``padded_units`` column), then cut to the real
size, so they are the engine's weights bit for bit; the readout is retrained the same way.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from esnsweep.core import engine, esn, grid, settings
from esnsweep.runtime import studies


@dataclasses.dataclass
class Network:
    """One rebuilt network. Shapes: W (N, N), W_fb (N, L), W_in (N, K), W_bias (N,) (the
    input bias, zero without one), W_out (L, N), ``leak_rate`` a scalar (1 = no leak),
    teacher (steps + 1, L) = d(0..steps), inputs (steps + 1, K) = u(0..steps),
    noise (steps + 1, N) or None = nu(0..steps) (nu(n) is added to x(n) for
    1 <= n <= washout + sampling), states (sampling, N) = the harvested x(n) the readout was
    trained on."""

    W: np.ndarray
    W_fb: np.ndarray
    W_in: np.ndarray
    W_bias: np.ndarray
    W_out: np.ndarray
    leak_rate: float
    teacher: np.ndarray
    inputs: np.ndarray
    noise: np.ndarray | None
    states: np.ndarray
    washout: int
    sampling: int
    test: int
    output_activation: str
    reset_before_test: bool
    raw_spectral_radius: float
    reservoir_redraws: int
    extra: Any  # the study's payload of the task (TaskData.extra; the motor study's coding)
    row: dict


def _get(row, key):
    value = row[key]
    return value.item() if hasattr(value, "item") else value


def task_config(row) -> dict:
    return json.loads(_get(row, "task_config"))


def esn_config(row) -> dict:
    keys = ("washout", "sampling", "test", "spectral_squarings", "max_redraws")
    out = {k: int(_get(row, k)) for k in keys}
    out.update(readout=_get(row, "readout"), dtype=_get(row, "dtype"),
               recurrent=bool(row.get("recurrent", True)))
    return out


@functools.lru_cache(maxsize=None)
def _builder(s: esn.Settings):
    """jit of one network's weights (from its recorded draw and raw radius), trained readout,
    states and noise (compiled once per Settings)."""

    def build(params, d, u, recorded):
        weights = esn.make_weights(params, s, recorded)
        nkey = esn.noise_key(params)
        _, states = esn.harvest(weights, params, d, u, s)
        targets = d[s.washout + 1 : s.washout + s.sampling + 1]
        w_out, _ = esn.train_readout(states, targets, params.n_units, s, params.ridge)
        if s.noise:
            noise = jax.vmap(
                lambda n: esn.state_noise(nkey, n, params.n_units, params.noise_level, s)
            )(jnp.arange(s.steps + 1))
        else:
            noise = jnp.zeros((0, s.n_pad))
        return weights, w_out, noise, states

    return jax.jit(build)


def rebuild(row) -> Network:
    """The network of one result row (a pandas Series or a dict)."""
    row = dict(row)
    task = task_config(row)
    ecfg = esn_config(row)
    data = studies.get(task["name"]).build(task, ecfg, int(_get(row, "seed")))
    n_units = int(_get(row, "n_units"))
    n_pad = int(_get(row, "padded_units"))
    values = {a: [_get(row, a)] for a in grid.AXES}
    s = settings.settings_for(ecfg, data, n_pad, **grid.features(values))
    key = engine.network_keys(int(_get(row, "seed")), _get(row, "pairing"),
                              [_get(row, "rng_stream")])[0]
    params = esn.NetworkParams(
        key=key, **{a.name: jnp.asarray(_get(row, a.name), a.dtype) for a in grid.GRID_AXES})
    d = jnp.asarray(data.teacher)
    u = jnp.asarray(data.inputs)
    recorded = (jnp.float64(_get(row, "raw_spectral_radius")),
                jnp.int32(_get(row, "reservoir_redraws")))
    weights, w_out, noise, states = jax.tree_util.tree_map(
        np.asarray, _builder(s)(params, d, u, recorded))
    n = n_units
    return Network(
        W=np.asarray(weights.w[:n, :n], np.float64),
        W_fb=np.asarray(weights.w_fb[:n], np.float64),
        W_in=np.asarray(weights.w_in[:n], np.float64),
        W_bias=np.asarray(weights.w_bias[:n], np.float64),
        W_out=np.asarray(w_out[:, :n], np.float64),
        leak_rate=float(_get(row, "leak_rate")),
        teacher=np.asarray(d, np.float64),
        inputs=np.asarray(u, np.float64),
        noise=np.asarray(noise[:, :n], np.float64) if s.noise else None,
        states=np.asarray(states[:, :n], np.float64),
        washout=s.washout,
        sampling=s.sampling,
        test=s.test,
        output_activation=s.output_activation,
        reset_before_test=s.reset_before_test,
        raw_spectral_radius=float(weights.raw_radius),
        reservoir_redraws=int(weights.redraws),
        extra=data.extra,
        row=row,
    )


def free_run(net: Network) -> np.ndarray:
    """The rebuilt network's outputs y(n) over its free run (test, L), in NumPy float64:
    teacher forcing through washout and sampling (with its recorded state noise), then the
    closed loop feeding back y(n-1), from x = 0 if the task resets before its test."""
    w, s = net.washout, net.sampling
    x = np.zeros(net.W.shape[0])
    for n in range(1, w + s + 1):
        x = esn.reservoir_step(x, net.inputs[n], net.teacher[n - 1], net.W, net.W_in,
                               net.W_fb, xp=np, leak_rate=net.leak_rate, w_bias=net.W_bias)
        if net.noise is not None:
            x = x + net.noise[n]
    if net.reset_before_test:
        x = np.zeros_like(x)
    y = esn.readout(net.W_out, x, net.output_activation, xp=np)
    ys = np.empty((net.test, net.W_out.shape[0]))
    with np.errstate(all="ignore"):
        for k, n in enumerate(range(w + s + 1, w + s + net.test + 1)):
            x = esn.reservoir_step(x, net.inputs[n], y, net.W, net.W_in, net.W_fb, xp=np,
                                   leak_rate=net.leak_rate, w_bias=net.W_bias)
            y = esn.readout(net.W_out, x, net.output_activation, xp=np)
            ys[k] = y
    return ys
