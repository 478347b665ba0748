"""Random reservoir weights from a per-network PRNG key (pure JAX, unbatched).

Every random draw is made so that an entry's value depends only on the key and the entry's
(row, column) index, never on the padded size the engine runs the network at: each row ``i``
draws from ``fold_in(key, i)`` a 1-D vector, and 1-D threefry draws in partitionable mode
have the prefix property (``uniform(k, (8,))[:5] == uniform(k, (5,))``). So a network of 37
units is the same network whether it runs padded to 40, 64 or unpadded, which is what lets
``esnsweep.rebuild`` and the tests rebuild it exactly.

Spectral radius (SCIENCE.md §1.2): ``W = spectral_radius * W0 / rho(W0)``. ``rho`` is
computed on the device by Gelfand's formula with repeated squaring,
``rho(A) = lim_k ||A^k||^(1/k)`` with ``k = 2^m``:

    B_0 = A / ||A||,  B_{j+1} = B_j^2 / ||B_j^2||,
    log rho ~= log ||A|| + sum_j log ||B_j^2|| / 2^(j+1)

The error is ``log(C) / 2^m`` where ``C = ||A^k|| / rho^k`` is bounded by the eigenvector
condition (and, for nearly defective matrices, grows only polynomially in ``k``); with the
default ``m = 48`` it is far below the 1e-6 the study needs (checked against
``numpy.linalg.eigvals`` in the tests). Unlike LAPACK ``geev`` this batches on any device.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

# Below this spectral radius a raw matrix counts as nilpotent and is redrawn (§1.2).
DEGENERATE_RADIUS = 1e-10


def uniform_rows(key, n_rows: int, n_cols: int, dtype=jnp.float64) -> jax.Array:
    """U[0, 1) matrix (n_rows, n_cols); entry (i, j) depends only on (key, i, j)."""
    rows = jnp.arange(n_rows, dtype=jnp.uint32)
    return jax.vmap(lambda i: jax.random.uniform(jax.random.fold_in(key, i), (n_cols,), dtype))(
        rows
    )


def unit_mask(n_units, n_pad: int) -> jax.Array:
    """Boolean (n_pad,): True for the first ``n_units`` (real) units."""
    return jnp.arange(n_pad) < n_units


def draw_raw_reservoir(key, n_units, connectivity, n_pad: int) -> jax.Array:
    """Raw reservoir W0 (n_pad, n_pad): entries nonzero with probability ``connectivity``,
    nonzero values U[-1, 1), zero outside the leading (n_units, n_units) block."""
    k_mask, k_value = jax.random.split(key)
    active = unit_mask(n_units, n_pad)
    keep = (uniform_rows(k_mask, n_pad, n_pad) < connectivity) & active[:, None] & active[None, :]
    values = 2.0 * uniform_rows(k_value, n_pad, n_pad) - 1.0
    return jnp.where(keep, values, 0.0)


def spectral_radius(a: jax.Array, squarings: int = 48) -> jax.Array:
    """Spectral radius of a square matrix by Gelfand's formula (module docstring)."""
    norm0 = jnp.sqrt(jnp.sum(a * a))
    safe0 = jnp.where(norm0 > 0, norm0, 1.0)
    b = a / safe0
    log_rho = jnp.where(norm0 > 0, jnp.log(safe0), -jnp.inf)

    def body(j, carry):
        b, log_rho = carry
        b2 = b @ b
        s = jnp.sqrt(jnp.sum(b2 * b2))
        positive = s > 0
        safe = jnp.where(positive, s, 1.0)
        log_rho = jnp.where(positive, log_rho + jnp.log(safe) * 0.5 ** (j + 1.0), -jnp.inf)
        return jnp.where(positive, b2 / safe, 0.0), log_rho

    _, log_rho = jax.lax.fori_loop(0, squarings, body, (b, log_rho))
    return jnp.exp(log_rho)


def draw_reservoir(key, n_units, connectivity, n_pad: int, squarings: int, max_redraws: int):
    """Raw reservoir with its spectral radius, redrawn while nilpotent.

    Try ``t`` draws from ``fold_in(key, t)``. Returns ``(W0, rho, redraws)``; when every
    try is degenerate, ``rho < DEGENERATE_RADIUS`` and ``redraws == max_redraws``.
    """

    def attempt(t):
        w0 = draw_raw_reservoir(jax.random.fold_in(key, t), n_units, connectivity, n_pad)
        return w0, spectral_radius(w0, squarings)

    def cond(carry):
        _, rho, t = carry
        return (rho < DEGENERATE_RADIUS) & (t < max_redraws)

    def body(carry):
        _, _, t = carry
        w0, rho = attempt(t + 1)
        return w0, rho, t + 1

    # One copy of the drawing code (the loop body) keeps the compiled program small.
    start = (jnp.zeros((n_pad, n_pad)), jnp.float64(0.0), jnp.int32(-1))
    return jax.lax.while_loop(cond, body, start)


def draw_dense(key, n_units, n_cols: int, n_pad: int) -> jax.Array:
    """Dense U[-1, 1) matrix (n_pad, n_cols), zero rows for padded units (feedback/input)."""
    values = 2.0 * uniform_rows(key, n_pad, n_cols) - 1.0
    return jnp.where(unit_mask(n_units, n_pad)[:, None], values, 0.0)
