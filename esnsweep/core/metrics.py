"""Error measures of one network (pure JAX; docs/science/motor.md §A6).

All variances are population variances (divide by T) over the window being scored, the
reading of the paper's eq. (4), which divides the squared error by ``T sigma_i^2``.

    NRMSE_sum    = sqrt( sum_i sum_t (d_i - y_i)^2 / (T sigma_i^2) )      eq. (4), headline
    NMSE_i       = mean_t (d_i - y_i)^2 / sigma_i^2
    NRMSE_mean   = NRMSE_sum / sqrt(L)
    NRMSE_pooled = sqrt( sum_i sum_t e^2 / (T sum_i sigma_i^2) )
    NRMSE_aligned: NRMSE_sum over the last 2P steps, minimised over the P circular shifts of
                   the periodic reference (removes free-run phase drift).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

# Non-finite or larger than this counts as diverged (docs/science/esn.md §1.4).
DIVERGED_ABOVE = 1e30


def nrmse_from_sse(sse, d):
    """Eq. (4) from the summed squared error ``sse`` (L,) of each output over ``d`` (T, L)."""
    return jnp.sqrt(jnp.sum(sse / d.shape[0] / jnp.var(d, axis=0)))


class FreeRunMetrics(NamedTuple):
    nrmse: jax.Array
    nrmse_mean: jax.Array
    nrmse_pooled: jax.Array
    nrmse_aligned: jax.Array
    nmse: jax.Array
    amplitude_ratio: jax.Array


def free_run_metrics(y, d, period: int) -> FreeRunMetrics:
    """Metrics of a free run ``y`` against the teacher ``d`` (both (T, L)).

    ``period``: samples per loop of a periodic teacher for the aligned error (0 = not
    periodic: ``nrmse_aligned`` is NaN).
    """
    var = jnp.var(d, axis=0)
    mse = jnp.mean((d - y) ** 2, axis=0)
    nmse = mse / var
    total = jnp.sqrt(jnp.sum(nmse))
    pooled = jnp.sqrt(jnp.sum(mse) / jnp.sum(var))
    if period > 0:
        window = min(2 * period, d.shape[0])
        y_w, d_w = y[-window:], d[-window:]
        # d is periodic with period P: shifting the reference by k steps is d(n + k); the
        # loop is laid out so that loop[i] = d_w[i mod P].
        shifts = jnp.arange(period)
        index = (jnp.arange(window)[None, :] + shifts[:, None]) % period
        shifted = d_w[:period][index]  # (P, window, L)
        var_w = jnp.var(d_w, axis=0)
        aligned = jnp.min(
            jnp.sqrt(jnp.sum(jnp.mean((shifted - y_w[None]) ** 2, axis=1) / var_w, axis=-1))
        )
    else:
        aligned = jnp.float64(jnp.nan)
    std_y = jnp.std(y, axis=0)
    return FreeRunMetrics(
        nrmse=total,
        nrmse_mean=total / jnp.sqrt(d.shape[1]),
        nrmse_pooled=pooled,
        nrmse_aligned=aligned,
        nmse=nmse,
        amplitude_ratio=std_y / jnp.sqrt(var),
    )


def recovery_steps(sq_err, threshold, window: int = 20):
    """Steps from the start of ``sq_err`` until the ``window``-step running mean of the
    squared error first falls to ``threshold`` (counting the window); -1 if it never does."""
    if sq_err.shape[0] < window:
        return jnp.int32(-1)
    c = jnp.concatenate([jnp.zeros(1), jnp.cumsum(sq_err)])
    running = (c[window:] - c[:-window]) / window  # mean over [k, k + window)
    ok = running <= threshold
    first = jnp.argmax(ok)
    return jnp.where(jnp.any(ok), first + window, -1).astype(jnp.int32)


def is_diverged(value):
    """Non-finite or above DIVERGED_ABOVE (works on NumPy and JAX arrays)."""
    return ~(abs(value) <= DIVERGED_ABOVE)
