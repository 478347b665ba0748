"""Random reservoir weights from a per-network PRNG key (pure JAX, unbatched).

Every random draw is made so that an entry's value depends only on the key and the entry's
(row, column) index, never on the padded size the engine runs the network at: each row ``i``
draws from ``fold_in(key, i)`` a 1-D vector, and 1-D threefry draws in partitionable mode
have the prefix property (``uniform(k, (8,))[:5] == uniform(k, (5,))``). So a network of 37
units is the same network whether it runs padded to 40, 64 or unpadded, which is what lets
``esnsweep.rebuild`` and the tests rebuild it exactly.

Spectral radius (SCIENCE.md §1.2): ``W = spectral_radius * W0 / rho(W0)``. ``rho`` is
computed on the device, batched, without LAPACK ``geev`` on the big matrix, in two stages:

1. Gelfand's formula with repeated squaring amplifies the dominant eigen-directions,
   ``rho(A) = lim_k ||A^k||^(1/k)`` with ``k = 2^m``::

       B_0 = A / ||A||,  B_{j+1} = B_j^2 / ||B_j^2||,
       log U_m = log ||A|| + sum_j log ||B_j^2|| / 2^(j+1)

   ``U_m = ||A^(2^m)||_F^(1/2^m) >= rho`` is an upper bound with relative error
   ``log(C) / 2^m`` (``C`` from the eigenvector conditioning): ~1e-3 after 10 squarings,
   ~1e-9 after 32.
2. Rayleigh-Ritz on the amplified subspace: ``Q = orth(B_m V)`` for a fixed (p = 8)-column
   ``V``, ``H = Q^T A Q``, Ritz pairs ``(lambda_i, Q y_i)`` of ``H``. ``B_m V`` spans the
   dominant p-dimensional invariant subspace up to ``(|lambda_(p+1)| / rho)^(2^m)``, so after
   ``RITZ_SQUARINGS = 10`` squarings the dominant Ritz pair is an eigenpair to rounding. Only
   pairs whose residual ``||A Q y - lambda Q y|| / (||A|| ||Q y||)`` is below ``RITZ_TOLERANCE``
   count (directions lost to rounding in ``B_m`` give spurious, unconverged pairs); ``rho``
   is the largest accepted ``|lambda_i|``, capped by ``U_m``.

A matrix with no accepted pair (near-ties of more than p moduli; ~0.3 % of the study's
N = 100 draws) goes on squaring up to ``spectral_squarings`` and takes the Gelfand value.
Against ``numpy.linalg.eigvals`` on 10,000 study-like draws (N = 10..100, connectivity
0.1..0.9) the largest relative error was 6e-10, from Gelfand fallbacks (the tests assert
<= 1e-6); the cost is 10 squarings instead of 32. Unlike ``geev`` this batches on any device.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

# Below this spectral radius a raw matrix counts as nilpotent and is redrawn (§1.2).
DEGENERATE_RADIUS = 1e-10


def uniform_rows(key, n_rows: int, n_cols: int, dtype=jnp.float64) -> jax.Array:
    """U[0, 1) matrix (n_rows, n_cols); entry (i, j) depends only on (key, i, j)."""
    rows = jnp.arange(n_rows, dtype=jnp.uint32)
    return jax.vmap(lambda i: jax.random.uniform(jax.random.fold_in(key, i), (n_cols,), dtype))(
        rows
    )


def shared_matmul(a, b) -> jax.Array:
    """``a @ b.T`` for ``a`` (T, K) shared by every network of a batch and ``b`` (N, K) per
    network, written elementwise.

    Under ``vmap`` a plain matmul with one unbatched operand becomes one GEMM over the whole
    batch, whose blocking (and so rounding) depends on a network's position and the batch
    size; elementwise products round every network alike. Few columns (the outputs fed
    back, a few inputs) are an unrolled sum of outer products, which XLA fuses into one
    loop; many (camera inputs) a multiply-reduce.
    """
    t, k = a.shape
    if k == 0:
        return jnp.zeros((t, b.shape[0]), jnp.result_type(a, b))
    if k <= 16:
        out = a[:, 0:1] * b[None, :, 0]
        for j in range(1, k):
            out = out + a[:, j : j + 1] * b[None, :, j]
        return out
    return jnp.sum(a[:, None, :] * b[None, :, :], axis=-1)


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


# Stage 2 of the spectral radius (module docstring): squarings before Rayleigh-Ritz, subspace
# dimension, residual below which a Ritz pair counts as converged.
RITZ_SQUARINGS = 10
RITZ_DIM = 8
RITZ_TOLERANCE = 1e-10


def _square(j, carry):
    """One Gelfand step: B <- B^2 / ||B^2||, log U += log ||B^2|| / 2^(j+1)."""
    b, log_rho = carry
    b2 = b @ b
    s = jnp.sqrt(jnp.sum(b2 * b2))
    positive = s > 0
    safe = jnp.where(positive, s, 1.0)
    log_rho = jnp.where(positive, log_rho + jnp.log(safe) * 0.5 ** (j + 1.0), -jnp.inf)
    return jnp.where(positive, b2 / safe, 0.0), log_rho


@functools.lru_cache(maxsize=None)
def _ritz_start(n: int, p: int) -> np.ndarray:
    """The fixed start block V (n, p) of the Ritz stage, U[-0.5, 0.5), a constant of the
    compiled program. Row i comes from its own NumPy stream, so a padded network sees the
    same V, and nothing is compiled to make it."""
    return np.stack([np.random.default_rng([0x5EED, i]).uniform(-0.5, 0.5, p) for i in range(n)])


def _ritz_radius(a, b, norm_a):
    """Largest |lambda| over the converged Ritz pairs of ``a`` on ``orth(b V)``; -1 if none."""
    n = a.shape[0]
    p = min(RITZ_DIM, n)
    v = _ritz_start(n, p)
    q, _ = jnp.linalg.qr(shared_matmul(b, v.T))
    aq = a @ q
    lam, y = jnp.linalg.eig(q.T @ aq)
    qy = q.astype(lam.dtype) @ y
    residual = jnp.sqrt(jnp.sum(jnp.abs(aq.astype(lam.dtype) @ y - qy * lam[None, :]) ** 2, 0))
    scale = norm_a * jnp.sqrt(jnp.sum(jnp.abs(qy) ** 2, axis=0))
    converged = residual <= RITZ_TOLERANCE * scale
    return jnp.max(jnp.where(converged, jnp.abs(lam), -1.0))


def spectral_radius(a: jax.Array, squarings: int = 32) -> jax.Array:
    """Spectral radius of a square matrix: Gelfand squarings + Rayleigh-Ritz (module
    docstring); ``squarings`` caps the Gelfand fallback."""
    norm0 = jnp.sqrt(jnp.sum(a * a))
    safe0 = jnp.where(norm0 > 0, norm0, 1.0)
    b = a / safe0
    log_rho = jnp.where(norm0 > 0, jnp.log(safe0), -jnp.inf)
    first = min(RITZ_SQUARINGS, squarings)
    b, log_rho = jax.lax.fori_loop(0, first, _square, (b, log_rho))
    bound = jnp.exp(log_rho)
    ritz = jnp.minimum(_ritz_radius(a, b, safe0), bound)
    accepted = (ritz >= 0) & (bound > 0)

    def more(carry):
        j, b, log_rho = carry
        return (~accepted) & (j < squarings)

    def square(carry):
        j, b, log_rho = carry
        b, log_rho = _square(j, (b, log_rho))
        return j + 1, b, log_rho

    # Under vmap the loop runs while any network of the batch still needs it.
    _, _, log_rho = jax.lax.while_loop(more, square, (jnp.int32(first), b, log_rho))
    return jnp.where(accepted, ritz, jnp.exp(log_rho))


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
