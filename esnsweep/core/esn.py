"""One echo state network, end to end: weights, teacher forcing, readout, free run, metrics.

Pure, unbatched JAX functions of ``(key, params, data)``; ``esnsweep.core.engine`` applies
``vmap`` and ``jit`` at one boundary. Equations (docs/science/esn.md §1.1):

    x(n) = (1 - a) x(n-1) + a tanh(W x(n-1) + W_in u(n) + W_fb y_fb(n-1) + W_b) + nu(n)   (E1)
    y(n) = f_out(W_out x(n))                                           (E2)

with leak rate ``a`` (``leak_rate``; a = 1, the default, is the papers' network and runs
without the leak terms) and input bias ``W_b = input_bias * B``, a constant input through
its own U[-1, 1) weights (0 = none, the default, compiled out),

``x(0) = 0``, ``y_fb(n-1) = d(n-1)`` during washout and sampling (teacher forcing) and
``y(n-1)`` in the free run. Sampling rows ``x(n)`` (n = washout+1 .. washout+sampling) are
regressed on ``d(n)``. The free run starts from ``y(washout+sampling) = W_out
x(washout+sampling)`` and is compared with ``d(n)`` over the test window.

Padding: a network of ``n_units`` runs inside arrays of ``n_pad >= n_units`` units. Padded
units have zero rows and columns in every weight matrix and no noise, so their state is
exactly 0 and contributes exactly-zero singular values to the readout.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from esnsweep.core import metrics, reservoir
from esnsweep.core.settings import Settings

EPS64 = float(jnp.finfo(jnp.float64).eps)


class NetworkParams(NamedTuple):
    """Per-network values (batched by the engine). Shapes are scalars.

    ``key`` is the raw uint32[2] key data of the network's random stream.
    """

    key: jax.Array
    n_units: jax.Array
    connectivity: jax.Array
    spectral_radius: jax.Array
    feedback_range: jax.Array
    input_scaling: jax.Array
    noise_level: jax.Array
    leak_rate: jax.Array
    ridge: jax.Array
    input_bias: jax.Array


class Weights(NamedTuple):
    """A network's weights: W (n_pad, n_pad), or :class:`esnsweep.core.reservoir.Sparse`
    rows of ``s.row_width``; W_fb (n_pad, L), W_in (n_pad, K), the bias W_b (n_pad,);
    ``overflow``: a sparse row had more non-zeros than its width (the network must run
    dense)."""

    w: jax.Array | reservoir.Sparse
    w_fb: jax.Array
    w_in: jax.Array
    w_bias: jax.Array
    raw_radius: jax.Array
    redraws: jax.Array
    overflow: jax.Array


def _draw_reservoir(params: NetworkParams, s: Settings):
    """``(W0, rho, redraws, overflow)``: the raw reservoir from sub-key 0 (dense, or in rows
    of ``s.row_width``), redrawn while nilpotent."""
    k_res = jax.random.fold_in(jax.random.wrap_key_data(params.key), 0)
    return reservoir.draw_reservoir(k_res, params.n_units, params.connectivity, s.n_pad,
                                    s.spectral_squarings, s.max_redraws, s.row_width)


def make_weights(params: NetworkParams, s: Settings, recorded=None) -> Weights:
    """Draw and scale the weights of one network (docs/science/esn.md §1.2).

    Sub-keys: 0 -> reservoir (redraw ``t`` uses ``fold_in(k_res, t)``), 1 -> feedback,
    2 -> input, 3 -> state noise, 4 -> bias. ``recorded = (raw_radius, redraws)`` (from a
    result row, or ``raw_radius`` shared by the networks of one raw reservoir) reuses that
    draw and radius instead of searching and estimating again, so a row rebuilds to exactly
    its network even if the radius estimator has changed since.
    """
    key = jax.random.wrap_key_data(params.key)
    k_res, k_fb, k_in = (jax.random.fold_in(key, i) for i in range(3))
    if recorded is None:
        w0, rho, redraws, overflow = _draw_reservoir(params, s)
    else:
        rho, redraws = recorded
        w0, overflow = reservoir.draw_raw(jax.random.fold_in(k_res, redraws), params.n_units,
                                          params.connectivity, s.n_pad, s.row_width)
    ok = rho >= reservoir.DEGENERATE_RADIUS
    scale = jnp.where(ok, params.spectral_radius / jnp.where(ok, rho, 1.0), 0.0)
    if not s.recurrent:
        scale = jnp.zeros_like(scale)
    w = reservoir.scaled(w0, scale)
    w_fb = params.feedback_range * reservoir.draw_dense(k_fb, params.n_units, s.n_outputs, s.n_pad)
    w_in = params.input_scaling * reservoir.draw_dense(k_in, params.n_units, s.n_inputs, s.n_pad)
    k_bias = jax.random.fold_in(key, 4)
    w_bias = params.input_bias * reservoir.draw_dense(k_bias, params.n_units, 1, s.n_pad)[:, 0]
    return Weights(w, w_fb, w_in, w_bias, rho, redraws, overflow)


def noise_key(params: NetworkParams):
    return jax.random.fold_in(jax.random.wrap_key_data(params.key), 3)


def state_noise(key, n, n_units, level, s: Settings):
    """nu(n) = level * (U[0,1)^N - 0.5) on real units (Jaeger's toolbox convention)."""
    u = jax.random.uniform(jax.random.fold_in(key, n), (s.n_pad,), jnp.float64)
    return jnp.where(reservoir.unit_mask(n_units, s.n_pad), level * (u - 0.5), 0.0)


def integrate(x_prev, pre, a, s: Settings):
    """The state update of (E1) from its pre-activation: ``tanh(pre)``, or with a leak
    ``(1 - a) x(n-1) + a tanh(pre)`` (``s.leaky``; otherwise the leak is not compiled in)."""
    if not s.leaky:
        return jnp.tanh(pre)
    return (1.0 - a) * x_prev + a * jnp.tanh(pre)


def harvest(weights: Weights, params: NetworkParams, teacher, inputs, s: Settings):
    """Teacher-forced run over washout + sampling.

    ``teacher`` (steps + 1, L): d(0..steps); ``inputs`` (steps + 1, K): u(0..steps).
    Returns ``(x_last, states)``: x(washout+sampling) (n_pad,) and the sampling states
    (sampling, n_pad) in the dynamics dtype.

    Each step is one (n_pad x n_pad) matvec, the drive ``W_fb d(n-1) + W_in u(n) + W_b`` and
    a tanh. The drive is formed inside the step from the shared rows d(n-1), u(n), where XLA
    fuses it with the tanh: precomputed for all steps, it was a (steps, n_pad) array per
    network, written and copied once more before the loop read it (6-8 % of a network's
    time), for the same values bit for bit.
    """
    dt = jnp.dtype(s.dtype)
    w = weights.w.astype(dt)
    a = params.leak_rate.astype(dt)
    key = noise_key(params)
    forced = s.washout + s.sampling

    def drive(d_prev, u):  # row n-1 of the teacher and row n of the inputs drive step n
        b = (reservoir.shared_matmul(d_prev[None, :], weights.w_fb)
             + reservoir.shared_matmul(u[None, :], weights.w_in))[0]
        if s.bias:
            b = b + weights.w_bias
        return b.astype(dt)

    def step(x, inp):
        n, d_prev, u = inp
        x = integrate(x, reservoir.matvec(w, x) + drive(d_prev, u), a, s)
        if s.noise:
            x = x + state_noise(key, n, params.n_units, params.noise_level, s).astype(dt)
        return x, x

    x0 = jnp.zeros(s.n_pad, dt)
    steps = jnp.arange(1, forced + 1)
    rows = (steps, teacher[:forced], inputs[1 : forced + 1])

    def inputs_of(a, b):
        return jax.tree_util.tree_map(lambda r: r[a:b], rows)

    x, _ = jax.lax.scan(step, x0, inputs_of(0, s.washout))
    x, states = jax.lax.scan(step, x, inputs_of(s.washout, forced))
    return x, states


def train_readout(states, targets, n_units, s: Settings, ridge=0.0):
    """Readout W_out (L, n_pad) from states M (S, n_pad) and targets T (S, L), in float64.

    pinv: ``W_out = (pinv(M) T)^T`` with MATLAB's cutoff ``max(S, N) * eps * s_max`` (N the
    real, unpadded size). It is computed stably without the (S, S) factor of an SVD of M: a
    Householder QR of the augmented ``[M | T] = Q [[R, z], [0, w]]`` gives ``pinv(M) T =
    pinv(R) z``, and the SVD of the small R has the singular values of M.
    ridge: ``W_out = T^T M (M^T M + beta I)^-1`` with ``beta = ridge`` (the network's own
    value), on the normal equations (two GEMMs and an (N, N) solve; no QR: beta bounds the
    conditioning, and it is what the NumPy oracle and ORC compute).
    Returns ``(W_out, rank)``; its callers run under ``jit``, where XLA drops the training
    error :func:`fit_readout` also computes.
    """
    w_out, rank, _ = fit_readout(states, targets, n_units, s, ridge)
    return w_out, rank


def fit_readout(states, targets, n_units, s: Settings, ridge=0.0):
    """:func:`train_readout` and its training error: ``(W_out, rank, sse)``, ``sse`` (L,) the
    summed squared error ``sum_n (d_i(n) - y_i(n))^2`` of each output on the sampling rows.

    With the pinv readout and a linear output, ``sse`` comes from the QR's small factors:
    ``[M | T] = Q [[R, z], [0, w]]`` with Q orthonormal, so ``T - M X = Q [z - R X; w]`` and
    ``sse = |z - R X|^2 + |w|^2`` per column, for the computed ``X = W_out^T``. That is the
    same residual as ``T - M X`` summed row by row, to rounding (where a fit is at rounding
    level, both are rounding noise), without a second pass over the S harvested states: at
    N = 20 that pass (and the batch-major copy of the states it needs) cost 0.1-0.3 ms of
    the network's 0.5-0.8. A tanh output or the ridge readout computes ``y = f(M X)``.
    """
    m = states.astype(jnp.float64)
    if s.readout == "ridge":
        w_out, rank = solve_ridge(normal_equations(m, targets, s), n_units, s, ridge)
        return w_out, rank, _direct_sse(w_out, m, targets, s)
    t = _regression_targets(targets, s)
    r_aug = jnp.linalg.qr(jnp.concatenate([m, t], axis=1), mode="r")
    r, z = r_aug[: s.n_pad, : s.n_pad], r_aug[: s.n_pad, s.n_pad :]
    u, sv, vt = jnp.linalg.svd(r, full_matrices=False)  # square: same factors, ~30 % faster
    tol = jnp.maximum(s.sampling, n_units).astype(jnp.float64) * EPS64 * sv[0]
    keep = sv > tol
    inv = jnp.where(keep, 1.0 / jnp.where(keep, sv, 1.0), 0.0)
    x = vt.T @ (inv[:, None] * (u.T @ z))
    if s.output_activation == "tanh":
        return x.T, jnp.sum(keep), _direct_sse(x.T, m, targets, s)
    w = r_aug[s.n_pad :, s.n_pad :]  # (L, L); no rows when S < n_pad + L (Q is then square)
    sse = jnp.sum((z - r @ x) ** 2, axis=0) + jnp.sum(w**2, axis=0)
    return x.T, jnp.sum(keep), sse


def _regression_targets(targets, s: Settings):
    """The targets the readout regresses on, float64: ``arctanh(d)`` for a tanh output."""
    t = targets.astype(jnp.float64)
    if s.output_activation == "tanh":
        t = jnp.arctanh(jnp.clip(t, -0.999, 0.999))
    return t


def one_at_a_time(f):
    """``f`` (a function of one network's arrays) that ``vmap`` runs network after network
    on the CPU (``jax.custom_batching.sequential_vmap``), where XLA's batched linear algebra
    measured slower than a loop of unbatched calls; batched as usual on an accelerator."""
    return jax.custom_batching.sequential_vmap(f) if jax.default_backend() == "cpu" else f


GRAM_BLOCK = 256


def gram(m):
    """``M^T M`` (n, n) of ``m`` (R, n) from its upper blocks of :data:`GRAM_BLOCK` columns,
    the lower ones their transposes: 0.6-0.75x the products of one ``m.T @ m``. Each entry
    is still one product over R; measured on XLA:CPU, one core, at 1,024 units (R = 3,000)
    134 against 209 ms, with the same bits as ``m.T @ m`` at 256-2,048 units (docs/speed.md)."""
    edges = list(range(0, m.shape[1], GRAM_BLOCK)) + [m.shape[1]]
    if len(edges) <= 2:
        return m.T @ m
    parts = [m[:, a:b] for a, b in zip(edges[:-1], edges[1:])]
    upper = {(i, j): parts[i].T @ parts[j] for i in range(len(parts))
             for j in range(i, len(parts))}
    return jnp.block([[upper[i, j] if j >= i else upper[j, i].T for j in range(len(parts))]
                      for i in range(len(parts))])


def normal_equations(m, targets, s: Settings):
    """``(M^T M (n_pad, n_pad), M^T T (n_pad, L))`` of the ridge readout, float64: what every
    ridge value of a ladder shares (:func:`solve_ridge` per value)."""
    m = m.astype(jnp.float64)
    return gram(m), m.T @ _regression_targets(targets, s)


def solve_ridge(normal, n_units, s: Settings, ridge):
    """``(W_out (L, n_pad), rank)``: ``(M^T M + beta I) W_out^T = M^T T`` with ``beta =
    ridge`` on the real units, from :func:`normal_equations`. One Cholesky solve per value
    (:func:`_spd_solve`): at 1,024 units batched 25.8 ms against 38.4 ms for an LU and
    200 ms for the eigendecomposition that would serve every value at once (docs/speed.md)."""
    gram, rhs = normal
    active = reservoir.unit_mask(n_units, s.n_pad)
    # Padded units have zero rows/columns; a unit diagonal there keeps the solve regular
    # and their weights exactly 0 (their right-hand side is 0).
    d = jnp.where(active, ridge, 1.0).astype(jnp.float64)
    return one_at_a_time(_spd_solve)(gram, d, rhs).T, jnp.sum(active)


def _spd_solve(gram, d, b):
    """``(gram + diag(d))^-1 b`` for a symmetric ``gram``: a Cholesky solve, or an LU solve
    where the Cholesky factor is not finite (a tiny ridge leaves the matrix numerically
    semi-definite). On the CPU one network at a time under ``vmap`` (:func:`one_at_a_time`),
    so the branch is taken per network, the LU costs only where it is needed, and the
    diagonal is added to one matrix at a time, not to a batch of copies."""
    i = jnp.arange(gram.shape[0])
    a = gram.at[i, i].add(d)
    x = jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(a, lower=True), b)
    return jax.lax.cond(jnp.all(jnp.isfinite(x)), lambda: x, lambda: jnp.linalg.solve(a, b))


def ladder(one, ridges, count):
    """``one(ridge)``'s outputs for ``ridges[:count]``, stacked ``(R, ...)`` (R =
    ``len(ridges)``; slots from ``count`` on are zeros, for the caller to drop).

    A loop whose trip count is data (``count``), so XLA compiles one body that it neither
    unrolls nor specialises: a ridge value's result is the same arithmetic whether its
    network is swept with one value or a ladder of many, and whatever slot it takes."""
    shapes = jax.eval_shape(one, ridges[0])
    out = jax.tree_util.tree_map(lambda a: jnp.zeros((ridges.shape[0],) + a.shape, a.dtype),
                                 shapes)

    def body(k, out):
        return jax.tree_util.tree_map(lambda o, v: o.at[k].set(v), out, one(ridges[k]))

    return jax.lax.fori_loop(0, count, body, out)


def _direct_sse(w_out, m, targets, s: Settings):
    return jnp.sum((readout_rows(w_out, m, s) - targets) ** 2, axis=0)


def reservoir_step(x, u, y_prev, w, w_in, w_fb, xp=jnp, leak_rate=1.0, w_bias=0.0):
    """One step of (E1) without noise, ``x(n) = (1 - a) x(n-1) + a tanh(W x(n-1) + W_in u(n)
    + W_fb y(n-1) + W_b)``, on NumPy (``xp=np``) or JAX arrays: the closed loop of a rebuilt
    network's replay and of a controller. The engine's loops compute the same step
    rearranged for speed (the drive W_in u + W_fb d + W_b summed apart), checked against the
    NumPy oracle in the tests."""
    h = xp.tanh(w @ x + w_in @ u + w_fb @ y_prev + w_bias)
    return h if leak_rate == 1.0 else (1.0 - leak_rate) * x + leak_rate * h


def readout(w_out, x, activation: str, xp=jnp):
    """y = W_out x, through tanh for ``activation == "tanh"``."""
    y = w_out @ x
    return xp.tanh(y) if activation == "tanh" else y


def output(w_out, x, s: Settings):
    return readout(w_out, x, s.output_activation)


def readout_rows(w_out, states, s: Settings):
    """y(n) for every row of ``states`` (T, n_pad): ``states @ W_out^T`` (T, L), which reads
    the states in the layout the loop wrote them (``W_out @ states^T`` made XLA transpose a
    copy of them first)."""
    y = states @ w_out.T
    return jnp.tanh(y) if s.output_activation == "tanh" else y


def free_run(weights: Weights, params: NetworkParams, w_out, x_start, inputs, s: Settings):
    """Free-running generation over the test window, feeding back y(n-1).

    Returns ``(outputs, states)``: (test, L) float64 and (test, n_pad) dynamics dtype.

    With a linear readout the fed-back output is ``W_fb y(n-1) = W_fb (W_out x(n-1))``: the
    loop carries only x and the outputs are one GEMM after it; a tanh readout keeps the
    explicit output in the loop. The feedback is applied as ``W_fb (W_out x)``, not through
    a fused ``W + W_fb W_out``: in the linear regime |W_fb| |W_out| reaches 1e5 and more
    (feedback 1e-15, readout 1e20), and the fused matrix would round W away (measured: NRMSE
    1.3e-5 instead of the 1.2e-6 of the explicit loop).
    """
    dt = jnp.dtype(s.dtype)
    a = params.leak_rate.astype(dt)
    if s.reset_before_test:
        x_start = jnp.zeros_like(x_start)
    start = s.washout + s.sampling
    drive = reservoir.shared_matmul(inputs[start + 1 : start + s.test + 1], weights.w_in)
    if s.bias:
        drive = drive + weights.w_bias[None, :]
    drive = drive.astype(dt)
    w, w_fb, w_out_dt = weights.w.astype(dt), weights.w_fb.astype(dt), w_out.astype(dt)

    if s.output_activation == "identity":

        def step(x, b):
            x = integrate(x, reservoir.matvec(w, x) + w_fb @ (w_out_dt @ x) + b, a, s)
            return x, x

        _, xs = jax.lax.scan(step, x_start, drive)
        ys = xs.astype(jnp.float64) @ w_out.T
        return ys, xs

    def step_tanh(carry, b):
        x, y = carry
        x = integrate(x, reservoir.matvec(w, x) + w_fb @ y + b, a, s)
        y = output(w_out_dt, x, s)
        return (x, y), (y, x)

    y0 = output(w_out_dt, x_start, s)
    _, (ys, xs) = jax.lax.scan(step_tanh, (x_start, y0), drive)
    return ys.astype(jnp.float64), xs


class Result(NamedTuple):
    """Per-network outputs of ``run_network`` (scalars unless noted)."""

    raw_radius: jax.Array
    redraws: jax.Array
    readout_rank: jax.Array
    max_abs_w_out: jax.Array
    train_nrmse: jax.Array
    nrmse: jax.Array
    nrmse_mean: jax.Array
    nrmse_pooled: jax.Array
    nrmse_aligned: jax.Array
    nmse_per_output: jax.Array  # (L,)
    amplitude_ratio: jax.Array  # (L,)
    saturation_fraction: jax.Array
    test_mse: jax.Array
    train_mse: jax.Array
    window_mse: jax.Array  # (len(s.windows),)
    recovery_steps: jax.Array  # (len(s.recoveries),), -1 = not recovered
    overflow: jax.Array  # a sparse row overflowed its width: the engine reruns it dense


def raw_radius(params: NetworkParams, s: Settings):
    """``(rho, redraws)`` of a network's raw reservoir (the first non-degenerate draw), the
    part of ``make_weights`` that networks sharing a raw reservoir share."""
    _, rho, redraws, _ = _draw_reservoir(params, s)
    return rho, redraws


def run_network(params: NetworkParams, teacher, inputs, s: Settings, recorded=None) -> Result:
    """Build, train and score one network.

    ``teacher`` (steps + 1, L) float64 and ``inputs`` (steps + 1, K) float64 are shared by all
    networks of a batch. ``recorded = (rho, redraws)``: the raw reservoir's radius, computed
    once for the networks that share it (``raw_radius``), instead of per network.
    """
    weights = make_weights(params, s, recorded)
    x_last, states = harvest(weights, params, teacher, inputs, s)
    targets = teacher[s.washout + 1 : s.washout + s.sampling + 1]
    w_out, rank, train_sse = fit_readout(states, targets, params.n_units, s, params.ridge)
    return _scored(weights, params, w_out, rank, train_sse, x_last, teacher, inputs, s)


def run_ladder(params: NetworkParams, ridges, count, teacher, inputs, s: Settings,
               recorded=None) -> Result:
    """:func:`run_network` of the ridge readout for the ridge values ``ridges[:count]``
    (``ridges`` (R,); ``params.ridge`` is not read): one draw, one harvest and one pair of
    normal equations, then per value a solve, the free run and its scores. Every leaf of the
    Result gains a leading (R,) axis (:func:`ladder`)."""
    weights = make_weights(params, s, recorded)
    x_last, states = harvest(weights, params, teacher, inputs, s)
    targets = teacher[s.washout + 1 : s.washout + s.sampling + 1]
    m = states.astype(jnp.float64)
    normal = normal_equations(m, targets, s)

    def one(ridge):
        w_out, rank = solve_ridge(normal, params.n_units, s, ridge)
        return _scored(weights, params, w_out, rank, _direct_sse(w_out, m, targets, s),
                       x_last, teacher, inputs, s)

    return ladder(one, ridges, count)


def _scored(weights: Weights, params: NetworkParams, w_out, rank, train_sse, x_last, teacher,
            inputs, s: Settings) -> Result:
    """The free run of a trained network from ``x_last`` and its :class:`Result`."""
    targets = teacher[s.washout + 1 : s.washout + s.sampling + 1]
    ys, xs = free_run(weights, params, w_out, x_last, inputs, s)
    start = s.washout + s.sampling
    d_free = teacher[start + 1 : start + s.test + 1]
    scored = s.scored
    free = metrics.free_run_metrics(ys[:scored], d_free[:scored], s.period)
    active = reservoir.unit_mask(params.n_units, s.n_pad)
    window = xs[scored - min(s.saturation_window, scored) : scored]
    saturated = (jnp.abs(window) > 0.99) & active[None, :]
    sq = jnp.mean((ys - d_free) ** 2, axis=1)  # (test,) squared error per free-run step
    test_mse = jnp.mean(sq[:scored])
    window_mse = jnp.array([jnp.mean(sq[a - start - 1 : b - start - 1]) for a, b in s.windows])
    threshold = jnp.maximum(10.0 * test_mse, 1e-7)
    recovery = jnp.array([
        metrics.recovery_steps(sq[a - start - 1 : b - start - 1], threshold)
        for a, b in s.recoveries
    ], dtype=jnp.int32)
    return Result(
        raw_radius=weights.raw_radius,
        redraws=weights.redraws,
        readout_rank=rank,
        max_abs_w_out=jnp.max(jnp.abs(w_out)),
        train_nrmse=metrics.nrmse_from_sse(train_sse, targets),
        nrmse=free.nrmse,
        nrmse_mean=free.nrmse_mean,
        nrmse_pooled=free.nrmse_pooled,
        nrmse_aligned=free.nrmse_aligned,
        nmse_per_output=free.nmse,
        amplitude_ratio=free.amplitude_ratio,
        saturation_fraction=jnp.sum(saturated) / (window.shape[0] * params.n_units),
        test_mse=test_mse,
        train_mse=jnp.sum(train_sse) / targets.size,
        window_mse=window_mse.reshape(len(s.windows)),
        recovery_steps=recovery.reshape(len(s.recoveries)),
        overflow=weights.overflow,
    )
