"""One network of an input-driven task over sequences (the data task), end to end.

Pure, unbatched JAX functions of ``(key, params, data)``, as :mod:`esnsweep.core.esn`; the
engine applies ``vmap`` and ``jit``. The reservoir is the same network (E1) with the same
weights (:func:`esnsweep.core.esn.make_weights`): for sequence s and step n = 1..T,

    x_s(n) = (1 - a) x_s(n-1) + a tanh(W x_s(n-1) + W_in u_s(n) + W_fb y_s(n-1) + W_b) + nu_s(n)

from x_s(0) = 0, with the teacher y_s(n-1) = d_s(n-1) fed back during the washout and the
training steps (teacher forcing; W_fb = 0 without output feedback) and state noise nu on
those steps only. All S sequences advance together (each step one (S x N) by (N x N)
product). The readout is fitted on the states of the training steps (or, to classify, on one
feature per training sequence: its last state, or its mean state after the washout):

    y(n) = W_out x(n) + b          (b = 0 unless ``readout_bias``: then the regression is
                                    centred, b = mean(d) - W_out mean(x), b not penalised)

by the pseudo-inverse or ridge regression of :func:`esnsweep.core.esn.train_readout`.

Test: without output feedback the test steps' states are those of the same run; with it the
run is repeated in closed loop, the output y(n-1) fed back on test steps (training steps are
the same run as before, bit for bit). A free run (one series, ``free_run`` = K steps)
starts from the state at the end of training and feeds the output back as the next input:
u(n0 + k) = y(n0 + k - 1), its outputs y(n0 + 1..n0 + K) compared with the targets there.

Metrics (test steps; population variances per output): NMSE_i = MSE_i / var_i,
``nrmse = sqrt(mean_i NMSE_i)``, ``r2 = 1 - mean_i NMSE_i``, the squared correlation of each
output with its target (per output; the memory curve), the free run's NRMSE and its valid
steps: the first k with ||y(n0+k) - d(n0+k)|| / RMS_k ||d(n0+k)|| > ``valid_threshold``,
less one (K when it never does). To classify: accuracy (argmax of the outputs) and the
recall of each class.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from esnsweep.core import esn, reservoir
from esnsweep.core.settings import Settings


class Shared(NamedTuple):
    """The task's arrays, the same for every network of a sweep (not batched).

    ``inputs`` (S, T+1, K), ``teacher`` (S, T+1, L) = d_s(0..T); ``noisy`` (T, S): steps
    that get state noise (washout and training); ``test_mask`` (T, S): test steps (fed
    back in closed loop); regress: ``train_rows``, ``test_rows`` flat state rows and
    ``train_targets`` (n_train, L), ``test_targets`` (n_test, L), ``free_start`` the flat row
    of the last training state and ``free_truth`` (K, L); classify: ``train_rows`` /
    ``test_rows`` the sequences, ``train_targets`` one-hot (n_train, C), ``test_targets``
    (n_test,) labels, ``feature_rows`` (S,) flat rows of the last states or ``feature_weights``
    (T, S) the mean's weights. ``scale`` (L,): data units per normalised target unit."""

    inputs: jax.Array
    teacher: jax.Array
    noisy: jax.Array
    test_mask: jax.Array
    train_rows: jax.Array
    test_rows: jax.Array
    train_targets: jax.Array
    test_targets: jax.Array
    free_start: jax.Array
    free_truth: jax.Array
    feature_rows: jax.Array
    feature_weights: jax.Array
    scale: jax.Array


class Result(NamedTuple):
    """Per-network outputs of :func:`run_network` (scalars unless noted; NaN where the
    objective has no such figure)."""

    raw_radius: jax.Array
    redraws: jax.Array
    readout_rank: jax.Array
    max_abs_w_out: jax.Array
    train_nrmse: jax.Array
    nrmse: jax.Array
    mse: jax.Array
    r2: jax.Array
    nmse_per_output: jax.Array  # (L,)
    r2_per_output: jax.Array  # (L,): squared correlation of each output with its target
    free_run_nrmse: jax.Array
    valid_steps: jax.Array
    accuracy: jax.Array
    train_accuracy: jax.Array
    recall: jax.Array  # (C,)
    saturation_fraction: jax.Array
    overflow: jax.Array  # a sparse row overflowed its width: the engine reruns it dense
    validation_nrmse: jax.Array  # esn.ridge_select=validation (NaN without)


def sequence_noise(key, n, s_index, n_units, level, s: Settings):
    """nu_s(n) on real units: ``level * (U[0,1)^N - 0.5)`` from ``fold_in(fold_in(key, s),
    n)`` (one stream per sequence, as :func:`esnsweep.core.esn.state_noise` per step)."""
    return esn.state_noise(jax.random.fold_in(key, s_index), n, n_units, level, s)


def harvest(weights: esn.Weights, params: esn.NetworkParams, sh: Shared, s: Settings,
            w_out=None, b_out=None):
    """The states x_s(n) of every sequence and step, (T, S, n_pad) in the dynamics dtype:
    teacher-forced, or with ``w_out`` in closed loop on the test steps."""
    dt = jnp.dtype(s.dtype)
    w = weights.w.astype(dt)
    a = params.leak_rate.astype(dt)
    key = esn.noise_key(params)
    n_seq = s.n_sequences
    seq_index = jnp.arange(n_seq)

    def step(x, inp):
        n, u, d_prev, noisy, test = inp
        b = reservoir.shared_matmul(u, weights.w_in)
        if s.feedback:
            fb = d_prev
            if w_out is not None:
                y_prev = x.astype(jnp.float64) @ w_out.T + b_out
                fb = jnp.where(test[:, None], y_prev, d_prev)
            b = b + reservoir.shared_matmul(fb, weights.w_fb)
        if s.bias:
            b = b + weights.w_bias[None, :]
        x = esn.integrate(x, reservoir.rows_times(x, w) + b.astype(dt), a, s)
        if s.noise:
            nu = jax.vmap(lambda i: sequence_noise(key, n, i, params.n_units,
                                                   params.noise_level, s))(seq_index)
            x = x + jnp.where(noisy[:, None], nu, 0.0).astype(dt)
        return x, x

    rows = (jnp.arange(1, s.seq_steps + 1), jnp.swapaxes(sh.inputs[:, 1:], 0, 1),
            jnp.swapaxes(sh.teacher[:, :-1], 0, 1), sh.noisy, sh.test_mask)
    _, states = jax.lax.scan(step, jnp.zeros((n_seq, s.n_pad), dt), rows)
    return states


def fit(m, t, n_units, s: Settings, ridge):
    """``(W_out (L, n_pad), b (L,), rank)`` from states ``m`` (R, n_pad) and targets ``t``
    (R, L), in float64; with ``readout_bias`` on centred data (b not penalised)."""
    m = m.astype(jnp.float64)
    if s.readout == "ridge":
        return solve(normal_equations(m, t, s), n_units, s, ridge)
    if not s.readout_bias:
        w_out, rank = esn.train_readout(m, t, n_units, s, ridge)
        return w_out, jnp.zeros(t.shape[1]), rank
    mu_m, mu_t = jnp.mean(m, axis=0), jnp.mean(t, axis=0)
    w_out, rank = esn.train_readout(m - mu_m, t - mu_t, n_units, s, ridge)
    return w_out, mu_t - w_out @ mu_m, rank


def normal_equations(m, t, s: Settings):
    """What every ridge value of a ladder shares: ``(M^T M, M^T T, mean(M), mean(T))`` of
    states ``m`` (R, n_pad) and targets ``t`` (R, L), centred with ``readout_bias`` (the
    means 0 without).

    Under ``vmap`` on the CPU the networks' normal equations are formed one after another
    (:func:`esnsweep.core.esn.one_at_a_time`): XLA:CPU's batched centring and product of
    (B, R, n_pad) ran 2.3-3.5x slower than B unbatched ones at 224 units and 1.2x at 1,024
    (docs/speed.md), and each network's arithmetic is then the same alone as in any batch."""
    def one(m, t):
        m = m.astype(jnp.float64)
        t = t.astype(jnp.float64)
        if not s.readout_bias:
            return (*esn.normal_equations(m, t, s), jnp.zeros(m.shape[1]),
                    jnp.zeros(t.shape[1]))
        mu_m, mu_t = jnp.mean(m, axis=0), jnp.mean(t, axis=0)
        return (*esn.normal_equations(m - mu_m, t - mu_t, s), mu_m, mu_t)

    return esn.one_at_a_time(one)(m, t)


def solve(normal, n_units, s: Settings, ridge):
    """``(W_out, b, rank)`` of one ridge value from :func:`normal_equations`."""
    gram, rhs, mu_m, mu_t = normal
    w_out, rank = esn.solve_ridge((gram, rhs), n_units, s, ridge)
    return w_out, mu_t - w_out @ mu_m, rank


def regression_metrics(y, d):
    """``(nrmse, r2, nmse (L,), mse (L,), squared correlation (L,))`` of predictions ``y``
    against targets ``d`` (R, L), population variances."""
    mse = jnp.mean((y - d) ** 2, axis=0)
    var = jnp.var(d, axis=0)
    nmse = mse / var
    dy, dd = y - jnp.mean(y, axis=0), d - jnp.mean(d, axis=0)
    corr2 = jnp.mean(dy * dd, axis=0) ** 2 / (jnp.mean(dy**2, axis=0) * var)
    return jnp.sqrt(jnp.mean(nmse)), 1.0 - jnp.mean(nmse), nmse, mse, corr2


def free_run(weights: esn.Weights, params: esn.NetworkParams, w_out, b_out, x0, s: Settings):
    """K closed-loop steps from state ``x0`` (n_pad,), the output fed back as the next input
    (and through W_fb with output feedback): outputs (K, L) float64."""
    dt = jnp.dtype(s.dtype)
    w = weights.w.astype(dt)
    a = params.leak_rate.astype(dt)

    def step(x, _):
        y_prev = x.astype(jnp.float64) @ w_out.T + b_out
        b = reservoir.shared_matmul(y_prev[None, :], weights.w_in)[0]
        if s.feedback:
            b = b + reservoir.shared_matmul(y_prev[None, :], weights.w_fb)[0]
        if s.bias:
            b = b + weights.w_bias
        x = esn.integrate(x, reservoir.matvec(w, x) + b.astype(dt), a, s)
        return x, x.astype(jnp.float64) @ w_out.T + b_out

    _, ys = jax.lax.scan(step, x0, None, length=s.free_run)
    return ys


def valid_steps(y, d, threshold):
    """Steps of a free run before its error ||y - d|| / RMS ||d|| first exceeds
    ``threshold`` (all K when it never does)."""
    err = jnp.sqrt(jnp.sum((y - d) ** 2, axis=1)) / jnp.sqrt(jnp.mean(jnp.sum(d**2, axis=1)))
    over = ~(err <= threshold)  # a non-finite error counts as over
    return jnp.where(jnp.any(over), jnp.argmax(over), y.shape[0]).astype(jnp.int32)


def run_network(params: esn.NetworkParams, sh: Shared, s: Settings, recorded=None) -> Result:
    """Build, train and score one network on the task's sequences (module docstring)."""
    weights = esn.make_weights(params, s, recorded)
    states = harvest(weights, params, sh, s)
    rows = _scoring_rows(states, sh, s)
    w_out, b_out, rank = fit(rows[0], sh.train_targets, params.n_units, s, params.ridge)
    held = _held_out(rows, sh, s)
    return _scored(weights, params, sh, s, states, rows, w_out, b_out, rank,
                   validation_nrmse(held, rows, sh, s, params.n_units, params.ridge))


def _held_out(rows, sh: Shared, s: Settings):
    """The normal equations of the training rows but the last ``s.validation_rows`` (None
    when the ridge is not chosen on a validation split)."""
    v = s.validation_rows
    if not v:
        return None
    return normal_equations(rows[0][:-v], sh.train_targets[:-v], s)


def validation_nrmse(held, rows, sh: Shared, s: Settings, n_units, ridge):
    """NRMSE on the last ``s.validation_rows`` training rows of the readout with ``ridge``
    fitted on the others (``held``: :func:`_held_out`); NaN without a validation split."""
    if held is None:
        return jnp.float64(jnp.nan)
    v = s.validation_rows
    w_out, b_out, _ = solve(held, n_units, s, ridge)
    return regression_metrics(rows[0][-v:] @ w_out.T + b_out, sh.train_targets[-v:])[0]


def run_ladder(params: esn.NetworkParams, ridges, count, sh: Shared, s: Settings,
               recorded=None) -> Result:
    """:func:`run_network` of the ridge readout for the ridge values ``ridges[:count]``
    (``ridges`` (R,); ``params.ridge`` is not read): one draw, one harvest and one pair of
    normal equations, then per value a solve and its scores (with output feedback, its
    closed-loop test run). Every leaf of the Result gains a leading (R,) axis
    (:func:`esnsweep.core.esn.ladder`)."""
    weights = esn.make_weights(params, s, recorded)
    states = harvest(weights, params, sh, s)
    rows = _scoring_rows(states, sh, s)
    normal = normal_equations(rows[0], sh.train_targets, s)
    held = _held_out(rows, sh, s)

    def one(ridge):
        w_out, b_out, rank = solve(normal, params.n_units, s, ridge)
        return _scored(weights, params, sh, s, states, rows, w_out, b_out, rank,
                       validation_nrmse(held, rows, sh, s, params.n_units, ridge))

    return esn.ladder(one, ridges, count)


def _features(states, sh: Shared, s: Settings):
    """One feature row per sequence to classify (its last state, or its mean state after
    the washout), float64 where averaged."""
    if s.state_mode == "last":
        return states.reshape(s.seq_steps * s.n_sequences, s.n_pad)[sh.feature_rows]
    return jnp.einsum("ts,tsn->sn", sh.feature_weights, states.astype(jnp.float64))


def _scoring_rows(states, sh: Shared, s: Settings):
    """``(train, test)``: the state (or feature) rows the readout is fitted on and those it
    is tested on, float64 (test: None with output feedback, whose test runs in closed loop).
    Gathered once, outside a ridge ladder's loop."""
    if s.objective == "classify":
        feats = _features(states, sh, s)
        return feats[sh.train_rows].astype(jnp.float64), feats[sh.test_rows]
    flat = states.reshape(s.seq_steps * s.n_sequences, s.n_pad)
    if s.row_spans:
        (a, b), (c, d) = s.row_spans
        train, test = flat[a:b], flat[c:d]
    else:
        train, test = flat[sh.train_rows], flat[sh.test_rows]
    return train.astype(jnp.float64), None if s.feedback else test


def _scored(weights: esn.Weights, params: esn.NetworkParams, sh: Shared, s: Settings, states,
            rows, w_out, b_out, rank, validation=jnp.nan) -> Result:
    """The :class:`Result` of a network with the readout ``(w_out, b_out)``; ``rows`` its
    :func:`_scoring_rows`; ``validation`` its :func:`validation_nrmse`."""
    active = reservoir.unit_mask(params.n_units, s.n_pad)
    nan = jnp.float64(jnp.nan)
    train, window = rows
    if s.objective == "classify":
        test_logits = window.astype(jnp.float64) @ w_out.T + b_out
        train_logits = train @ w_out.T + b_out
        pred = jnp.argmax(test_logits, axis=1)
        labels = sh.test_targets
        classes = jnp.arange(s.n_classes)
        hits = (pred[:, None] == classes[None]) & (labels[:, None] == classes[None])
        count = jnp.sum(labels[:, None] == classes[None], axis=0)
        recall = jnp.where(count > 0, jnp.sum(hits, axis=0) / jnp.maximum(count, 1), nan)
        finite = jnp.all(jnp.isfinite(test_logits)) & jnp.all(jnp.abs(test_logits) < 1e30)
        accuracy = jnp.where(finite, jnp.mean(pred == labels), nan)
        train_acc = jnp.mean(jnp.argmax(train_logits, axis=1)
                             == jnp.argmax(sh.train_targets, axis=1))
        saturated = (jnp.abs(window) > 0.99) & active[None, :]
        return Result(weights.raw_radius, weights.redraws, rank, jnp.max(jnp.abs(w_out)),
                      nan, nan, nan, nan, jnp.full(s.n_outputs, nan),
                      jnp.full(s.n_outputs, nan), nan, jnp.int32(-1), accuracy, train_acc,
                      recall, jnp.sum(saturated) / (window.shape[0] * params.n_units),
                      weights.overflow, jnp.float64(validation))
    train_pred = train @ w_out.T + b_out
    if s.feedback:
        closed = harvest(weights, params, sh, s, w_out, b_out)
        flat = closed.reshape(s.seq_steps * s.n_sequences, s.n_pad)
        window = flat[slice(*s.row_spans[1])] if s.row_spans else flat[sh.test_rows]
    pred = window.astype(jnp.float64) @ w_out.T + b_out
    nrmse, r2, nmse, mse, corr2 = regression_metrics(pred, sh.test_targets)
    train_nrmse = regression_metrics(train_pred, sh.train_targets)[0]
    free_nrmse, valid = nan, jnp.int32(-1)
    if s.free_run > 0:
        flat = states.reshape(s.seq_steps * s.n_sequences, s.n_pad)
        ys = free_run(weights, params, w_out, b_out, flat[sh.free_start], s)
        free_nrmse = regression_metrics(ys, sh.free_truth)[0]
        valid = valid_steps(ys, sh.free_truth, s.valid_threshold)
    saturated = (jnp.abs(window) > 0.99) & active[None, :]
    return Result(
        raw_radius=weights.raw_radius,
        redraws=weights.redraws,
        readout_rank=rank,
        max_abs_w_out=jnp.max(jnp.abs(w_out)),
        train_nrmse=train_nrmse,
        nrmse=nrmse,
        mse=jnp.mean(mse * sh.scale**2),
        r2=r2,
        nmse_per_output=nmse,
        r2_per_output=corr2,
        free_run_nrmse=free_nrmse,
        valid_steps=valid,
        accuracy=nan,
        train_accuracy=nan,
        recall=jnp.zeros(0),
        saturation_fraction=jnp.sum(saturated) / (window.shape[0] * params.n_units),
        overflow=weights.overflow,
        validation_nrmse=jnp.float64(validation),
    )
