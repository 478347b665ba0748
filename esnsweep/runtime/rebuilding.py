"""Rebuild the exact network of a result row as plain NumPy float64 arrays.

A row carries every parameter and the seed/stream of its network, so nothing else (not the
config, not the other rows) is needed. The weights are regenerated with the same JAX code
at the same padded size and matrix format the engine used (the ``padded_units``,
``sparse_row_width`` columns), then cut to the real size (a sparse matrix densified), so
they are the engine's weights bit for bit; the readout is retrained the same way.
"""

from __future__ import annotations

import dataclasses
import functools
import json
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from esnsweep.core import engine, esn, grid, reservoir, settings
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


@dataclasses.dataclass
class SequenceNetwork:
    """One rebuilt network of an input-driven task (:mod:`esnsweep.core.sequences`).
    Shapes: W (N, N), W_fb (N, L), W_in (N, K), W_bias (N,), W_out (L, N), b_out (L,) (the
    readout's intercept, 0 without ``readout_bias``), ``data`` the task's
    :class:`~esnsweep.core.taskdata.SequenceData` (its normalised sequences and roles),
    noise (S, T + 1, N) or None = nu_s(n), added to x_s(n) on washout and training steps."""

    W: np.ndarray
    W_fb: np.ndarray
    W_in: np.ndarray
    W_bias: np.ndarray
    W_out: np.ndarray
    b_out: np.ndarray
    leak_rate: float
    data: Any
    noise: np.ndarray | None
    feedback: bool
    raw_spectral_radius: float
    reservoir_redraws: int
    row: dict


@functools.lru_cache(maxsize=None)
def _sequence_builder(s: esn.Settings):
    from esnsweep.core import sequences

    def build(params, sh, recorded):
        weights = esn.make_weights(params, s, recorded)
        states = sequences.harvest(weights, params, sh, s)
        flat = states.reshape(s.seq_steps * s.n_sequences, s.n_pad)
        if s.objective == "classify":
            feats = (flat[sh.feature_rows] if s.state_mode == "last" else
                     jnp.einsum("ts,tsn->sn", sh.feature_weights, states.astype(jnp.float64)))
            w_out, b_out, _ = sequences.fit(feats[sh.train_rows], sh.train_targets,
                                            params.n_units, s, params.ridge)
        else:
            w_out, b_out, _ = sequences.fit(flat[sh.train_rows], sh.train_targets,
                                            params.n_units, s, params.ridge)
        key = esn.noise_key(params)
        if s.noise:
            noise = jax.vmap(lambda i: jax.vmap(lambda n: sequences.sequence_noise(
                key, n, i, params.n_units, params.noise_level, s))(
                jnp.arange(s.seq_steps + 1)))(jnp.arange(s.n_sequences))
        else:
            noise = jnp.zeros((0, 0, s.n_pad))
        return weights, w_out, b_out, noise

    return jax.jit(build)


def _rebuild_sequences(row: dict, data, ecfg: dict) -> SequenceNetwork:
    from esnsweep.core import engine as engine_mod
    from esnsweep.runtime.checks import ConfigError

    recorded_sha = row.get("data_sha256")
    found = (data.extra or {}).get("sha256")
    if recorded_sha and found != recorded_sha:
        raise ConfigError(f"the data file {row.get('data_path')!r} has changed since this row "
                          f"was computed (SHA-256 {str(found)[:12]}..., the row's "
                          f"{str(recorded_sha)[:12]}...); rebuild refuses other data")
    s, params, recorded = _network_of(row, data, ecfg)
    weights, w_out, b_out, noise = jax.tree_util.tree_map(
        np.asarray, _sequence_builder(s)(params, engine_mod.shared_arrays(data), recorded))
    n = int(_get(row, "n_units"))
    return SequenceNetwork(
        W=_dense(weights.w, s.n_pad)[:n, :n],
        W_fb=np.asarray(weights.w_fb[:n], np.float64),
        W_in=np.asarray(weights.w_in[:n], np.float64),
        W_bias=np.asarray(weights.w_bias[:n], np.float64),
        W_out=np.asarray(w_out[:, :n], np.float64), b_out=np.asarray(b_out, np.float64),
        leak_rate=float(_get(row, "leak_rate")), data=data,
        noise=np.asarray(noise[:, :, :n], np.float64) if s.noise else None,
        feedback=s.feedback, raw_spectral_radius=float(weights.raw_radius),
        reservoir_redraws=int(weights.redraws), row=row)


def _dense(w, n_pad: int) -> np.ndarray:
    """The reservoir matrix as a dense float64 array (a sparse row's entries put back)."""
    if isinstance(w, reservoir.Sparse):
        out = np.zeros((n_pad, n_pad))
        np.add.at(out, (np.arange(n_pad)[:, None], np.asarray(w.index)), np.asarray(w.value))
        return out
    return np.asarray(w, np.float64)


def _network_of(row: dict, data, ecfg: dict):
    """``(settings, params, recorded)`` of a row's network: its bucket's static settings at
    the padded size it ran at, its per-network parameters and key, its recorded raw
    reservoir (radius, redraws)."""
    n_pad = int(_get(row, "padded_units"))
    values = {a: [_get(row, a)] for a in grid.AXES}
    width = int(row.get("sparse_row_width", 0) or 0)  # rows from before sparse reservoirs: 0
    s = settings.settings_for(ecfg, data, n_pad, **grid.features(values), row_width=width)
    key = engine.network_keys(int(_get(row, "seed")), _get(row, "pairing"),
                              [_get(row, "rng_stream")])[0]
    params = esn.NetworkParams(
        key=key, **{a.name: jnp.asarray(_get(row, a.name), a.dtype) for a in grid.GRID_AXES})
    recorded = (jnp.float64(_get(row, "raw_spectral_radius")),
                jnp.int32(_get(row, "reservoir_redraws")))
    return s, params, recorded


def _task_for_rebuild(task: dict, row: dict) -> dict:
    """A data task's config with its file found again: the config's path, else the row's
    absolute ``data_path`` (a row read from another folder)."""
    import os

    path = task.get("data")
    if path and not os.path.exists(os.path.expanduser(str(path))) and row.get("data_path"):
        return {**task, "data": str(row["data_path"])}
    return task


def rebuild(row) -> Network:
    """The network of one result row (a pandas Series or a dict)."""
    from esnsweep.core.taskdata import SequenceData

    row = dict(row)
    task = _task_for_rebuild(task_config(row), row)
    ecfg = esn_config(row)
    data = studies.get(task["name"]).build(task, ecfg, int(_get(row, "seed")))
    if isinstance(data, SequenceData):
        return _rebuild_sequences(row, data, ecfg)
    n_units = int(_get(row, "n_units"))
    s, params, recorded = _network_of(row, data, ecfg)
    d = jnp.asarray(data.teacher)
    u = jnp.asarray(data.inputs)
    weights, w_out, noise, states = jax.tree_util.tree_map(
        np.asarray, _builder(s)(params, d, u, recorded))
    n = n_units
    return Network(
        W=_dense(weights.w, s.n_pad)[:n, :n],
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


def replay(net: SequenceNetwork) -> dict:
    """A rebuilt input-driven network run again in NumPy float64: ``states`` (T, S, N)
    (teacher-forced; closed loop on the test steps with output feedback), ``train`` /
    ``test`` (rows, L) predictions and their ``train_targets`` / ``test_targets``, the
    ``free_run`` outputs (K, L) and its ``free_truth``; to classify ``test_pred`` /
    ``test_labels`` (the predicted and true classes of the test sequences)."""
    from esnsweep.core.taskdata import TEST, TRAIN, WASHOUT

    d = net.data
    role = d.role[:, 1:].T  # (T, S)
    a, fb = net.leak_rate, net.feedback
    x = np.zeros((d.n_sequences, net.W.shape[0]))
    states = np.empty((d.steps,) + x.shape)
    with np.errstate(all="ignore"):
        for n in range(1, d.steps + 1):
            pre = x @ net.W.T + d.inputs[:, n] @ net.W_in.T + net.W_bias
            if fb:
                y_prev = x @ net.W_out.T + net.b_out
                teach = d.targets[:, n - 1]
                pre = pre + np.where((role[n - 1] == TEST)[:, None], y_prev, teach) @ net.W_fb.T
            x = (1 - a) * x + a * np.tanh(pre)
            if net.noise is not None:
                x = x + np.where((role[n - 1] != TEST)[:, None], net.noise[:, n], 0.0)
            states[n - 1] = x
    flat = states.reshape(-1, x.shape[1])
    out = {"states": states}
    if d.objective == "classify":
        seq = d.sequence_roles()
        if d.state == "last":
            feats = flat[d.last_rows()]
        else:
            w = (role != WASHOUT).astype(float)
            feats = np.einsum("ts,tsn->sn", w / np.maximum(w.sum(0, keepdims=True), 1), states)
        logits = feats @ net.W_out.T + net.b_out
        test = np.flatnonzero(seq == TEST)
        out.update(test_pred=np.argmax(logits[test], axis=1), test_labels=d.labels[test],
                   test_logits=logits[test])
        return out
    targets = np.swapaxes(d.targets[:, 1:], 0, 1).reshape(-1, d.n_outputs)
    train, test = d.rows(TRAIN), d.rows(TEST)
    out.update(train=flat[train] @ net.W_out.T + net.b_out, train_targets=targets[train],
               test=flat[test] @ net.W_out.T + net.b_out, test_targets=targets[test])
    if d.free_run:
        x = flat[train[-1]].copy()
        ys = np.empty((d.free_run, d.n_outputs))
        with np.errstate(all="ignore"):
            for k in range(d.free_run):
                y = x @ net.W_out.T + net.b_out
                pre = net.W @ x + net.W_in @ y + net.W_bias + (net.W_fb @ y if fb else 0.0)
                x = (1 - a) * x + a * np.tanh(pre)
                ys[k] = x @ net.W_out.T + net.b_out
        out.update(free_run=ys, free_truth=targets[test[: d.free_run]])
    return out
