"""Random reservoir weights from a per-network PRNG key (pure JAX, unbatched).

Every random draw is made so that an entry's value depends only on the key and the entry's
(row, column) index, never on the padded size the engine runs the network at: each row ``i``
draws from ``fold_in(key, i)`` a 1-D vector, and 1-D threefry draws in partitionable mode
have the prefix property (``uniform(k, (8,))[:5] == uniform(k, (5,))``). So a network of 37
units is the same network whether it runs padded to 40, 64 or unpadded, which is what lets
``esnsweep.rebuild`` and the tests rebuild it exactly.

Spectral radius (docs/science/esn.md §1.2): ``W = spectral_radius * W0 / rho(W0)``. ``rho`` is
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

Large reservoirs (``n_pad > KRYLOV_ABOVE``), where a squaring's ``n^3`` is the cost of a
whole network, take ``rho`` from restarted Arnoldi instead, which needs only products
``W0 v`` (so it runs on the sparse form too): ``KRYLOV_DIM`` steps from a fixed start
(classical Gram-Schmidt applied twice), the Ritz pairs of the Hessenberg ``H``, and while
none has a residual ``|h_(m+1,m) y_m| <= RITZ_TOLERANCE ||A||_F`` a restart from the dominant
Ritz vector (at most ``KRYLOV_RESTARTS``; then the dominant Ritz value). Against
``numpy.linalg.eigvals`` on N = 300..2000, connectivity 0.01..0.1, the largest relative error
was 3e-10 with at most 2 restarts (tests: <= 1e-8). One limit: a nilpotent matrix of that
size (a mean degree ``n c`` well below 1, an acyclic graph) may get a radius made of
rounding instead of being redrawn; the field's reservoirs (``n c`` >= 3) are far from it.

Sparse reservoirs (``Sparse``): each row's non-zeros in a fixed width ``K`` (ELLPACK: the
column indices ascending, then padding entries of value 0), the same entries the dense draw
makes, so that ``W x`` reads ``n K`` entries instead of ``n^2``. A row with more than ``K``
non-zeros is reported (``overflow``) and the engine runs that network dense.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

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


class Sparse(NamedTuple):
    """A reservoir matrix in fixed-width rows: ``W[i, index[i, k]] = value[i, k]``, both
    (n_pad, K); padding entries have value 0 (and any index)."""

    index: jax.Array
    value: jax.Array

    def astype(self, dtype) -> "Sparse":
        return Sparse(self.index, self.value.astype(dtype))


def scaled(w, c):
    """``c W`` for a dense or :class:`Sparse` ``w``."""
    return Sparse(w.index, w.value * c) if isinstance(w, Sparse) else w * c


def matvec(w, x) -> jax.Array:
    """``W x`` for a dense (n, n) or :class:`Sparse` ``w`` and ``x`` (n,)."""
    if isinstance(w, Sparse):  # indices are in range by construction; unchecked: ~10 % faster
        x = jnp.asarray(x)
        return jnp.sum(w.value * x.at[w.index].get(mode="promise_in_bounds"), axis=-1)
    return w @ x


def rows_times(x, w) -> jax.Array:
    """``X W^T`` for rows ``x`` (S, n) (``x_s -> W x_s``), dense or :class:`Sparse` ``w``."""
    if isinstance(w, Sparse):
        gathered = jnp.asarray(x).at[:, w.index].get(mode="promise_in_bounds")
        return jnp.sum(w.value[None] * gathered, axis=-1)
    return x @ w.T


def densify(w, n_pad: int) -> jax.Array:
    """The dense (n_pad, n_pad) matrix of ``w`` (itself when dense)."""
    if not isinstance(w, Sparse):
        return w
    rows = jnp.arange(n_pad)[:, None]
    return jnp.zeros((n_pad, n_pad), w.value.dtype).at[rows, w.index].add(w.value)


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


# Rows drawn at once by draw_raw_sparse.
SPARSE_DRAW_ROWS = 64


def draw_raw_sparse(key, n_units, connectivity, n_pad: int, width: int):
    """The raw reservoir of :func:`draw_raw_reservoir` (the same entries, from the same
    draws) in fixed-width rows: ``(Sparse, overflow)``, ``overflow`` True when a row has
    more than ``width`` non-zeros (their excess is dropped, so the caller must not use it).
    """
    k_mask, k_value = jax.random.split(key)
    active = unit_mask(n_units, n_pad)

    def row(i):
        u = jax.random.uniform(jax.random.fold_in(k_mask, i), (n_pad,), jnp.float64)
        v = jax.random.uniform(jax.random.fold_in(k_value, i), (n_pad,), jnp.float64)
        keep = (u < connectivity) & active & active[i]
        (index,) = jnp.nonzero(keep, size=width, fill_value=0)
        taken = jnp.arange(width) < jnp.sum(keep)
        return index.astype(jnp.int32), jnp.where(taken, 2.0 * v[index] - 1.0, 0.0), \
            jnp.sum(keep) > width

    # Rows in blocks: the dense draws of a whole matrix (2 n^2 values) never exist at once.
    index, value, over = jax.lax.map(row, jnp.arange(n_pad, dtype=jnp.uint32),
                                     batch_size=SPARSE_DRAW_ROWS)
    return Sparse(index, value), jnp.any(over)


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


# Restarted Arnoldi for large reservoirs (module docstring): above this padded size, the
# Krylov dimension, the most restarts.
KRYLOV_ABOVE = 256
KRYLOV_DIM = 200
KRYLOV_RESTARTS = 30
# Loops an Arnoldi pass is split into, each orthogonalising against the rows it needs.
ARNOLDI_BLOCKS = 4


def _arnoldi(mv, v0, m: int, blocks: int = ARNOLDI_BLOCKS):
    """``m`` Arnoldi steps of ``mv`` from ``v0``: ``(Q (m+1, n), H (m+1, m))`` with
    ``A Q[:m]^T = Q^T H``; classical Gram-Schmidt applied twice (as accurate as modified
    Gram-Schmidt, and two matrix-vector products per step instead of a loop).

    Step ``j`` orthogonalises against rows ``0..j`` of Q only. Shapes must be static, so the
    steps run in ``blocks`` loops, each reading the rows its last step needs: four loops
    read 63 % of the rows one loop over the whole basis reads, and took 0.80-0.86x its time
    at m = 200, N = 1,024 and 2,048 (the gathers of ``mv`` are the rest). The rows not yet
    filled are 0, so the loops give what one loop over all rows gives; on this project's CPU
    bit for bit (24 reservoirs of 300-2,000 units, dense and sparse), where eight loops
    differed in the last bits.
    """
    n = v0.shape[0]
    q = jnp.zeros((m + 1, n), v0.dtype).at[0].set(v0 / jnp.sqrt(jnp.sum(v0 * v0)))
    h = jnp.zeros((m + 1, m), v0.dtype)

    def steps(rows):
        def step(j, carry):
            q, h = carry
            basis = q[:rows]  # rows beyond j are still 0, so are their coefficients
            w = mv(q[j])
            c1 = basis @ w
            w = w - c1 @ basis
            c2 = basis @ w
            w = w - c2 @ basis
            beta = jnp.sqrt(jnp.sum(w * w))
            col = jnp.zeros(m + 1, v0.dtype).at[:rows].set(c1 + c2).at[j + 1].set(beta)
            q = q.at[j + 1].set(w / jnp.where(beta > 0, beta, 1.0))
            return q, h.at[:, j].set(col)

        return step

    bounds = np.linspace(0, m, min(blocks, m) + 1).round().astype(int)
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        q, h = jax.lax.fori_loop(int(lo), int(hi), steps(int(hi) + 1), (q, h))
    return q, h


def krylov_radius(mv, start, norm_a, m: int = KRYLOV_DIM, restarts: int = KRYLOV_RESTARTS):
    """Spectral radius from products ``mv(v) = A v`` by restarted Arnoldi (module
    docstring); ``start`` (n,) the first start vector, ``norm_a`` = ||A||_F."""

    def ritz(v):
        q, h = _arnoldi(mv, v, m)
        lam, y = jnp.linalg.eig(h[:m, :m])
        residual = jnp.abs(h[m, m - 1] * y[m - 1, :])
        converged = residual <= RITZ_TOLERANCE * norm_a
        best = jnp.max(jnp.where(converged, jnp.abs(lam), -1.0))
        top = jnp.argmax(jnp.abs(lam))
        vector = q[:m].T.astype(y.dtype) @ y[:, top]
        return best, jnp.abs(lam[top]), vector.real + vector.imag

    def more(carry):
        r, _, rho, _ = carry
        return (rho < 0) & (r <= restarts)

    def attempt(carry):
        r, v, _, _ = carry
        best, top, v_next = ritz(v)
        return r + 1, v_next, best, top

    first = ritz(start)
    _, _, rho, top = jax.lax.while_loop(more, attempt, (jnp.int32(1), first[2], *first[:2]))
    # Unconverged after every restart: the dominant Ritz value (to ~1e-6 at the field's sizes).
    return jnp.where(rho >= 0, rho, top)


def radius(w0, n_units, n_pad: int, squarings: int) -> jax.Array:
    """Spectral radius of a raw reservoir, dense or :class:`Sparse`: Gelfand + Ritz up to
    ``KRYLOV_ABOVE`` units (densified: that small, it costs little), restarted Arnoldi above
    (on the matrix as it is stored)."""
    if n_pad <= KRYLOV_ABOVE:
        return spectral_radius(densify(w0, n_pad), squarings)
    values = w0.value if isinstance(w0, Sparse) else w0
    norm_a = jnp.sqrt(jnp.sum(values * values))
    start = jnp.where(unit_mask(n_units, n_pad), _ritz_start(n_pad, 1)[:, 0], 0.0)
    return krylov_radius(lambda v: matvec(w0, v), start, jnp.where(norm_a > 0, norm_a, 1.0))


def draw_raw(key, n_units, connectivity, n_pad: int, width: int = 0):
    """``(W0, overflow)``: the raw reservoir dense (``width`` 0) or :class:`Sparse` in rows
    of ``width`` (:func:`draw_raw_sparse`; ``overflow`` always False when dense)."""
    if width:
        return draw_raw_sparse(key, n_units, connectivity, n_pad, width)
    return draw_raw_reservoir(key, n_units, connectivity, n_pad), jnp.bool_(False)


def draw_reservoir(key, n_units, connectivity, n_pad: int, squarings: int, max_redraws: int,
                   width: int = 0):
    """Raw reservoir with its spectral radius, redrawn while nilpotent.

    Try ``t`` draws from ``fold_in(key, t)``. Returns ``(W0, rho, redraws, overflow)``
    (``W0`` dense, or :class:`Sparse` in rows of ``width``); when every try is degenerate,
    ``rho < DEGENERATE_RADIUS`` and ``redraws == max_redraws``.
    """

    def attempt(t):
        w0, over = draw_raw(jax.random.fold_in(key, t), n_units, connectivity, n_pad, width)
        return w0, radius(w0, n_units, n_pad, squarings), over

    def cond(carry):
        _, rho, t, _ = carry
        return (rho < DEGENERATE_RADIUS) & (t < max_redraws)

    def body(carry):
        _, _, t, _ = carry
        w0, rho, over = attempt(t + 1)
        return w0, rho, t + 1, over

    # One copy of the drawing code (the loop body) keeps the compiled program small.
    empty = (Sparse(jnp.zeros((n_pad, width), jnp.int32), jnp.zeros((n_pad, width)))
             if width else jnp.zeros((n_pad, n_pad)))
    start = (empty, jnp.float64(0.0), jnp.int32(-1), jnp.bool_(False))
    return jax.lax.while_loop(cond, body, start)


def draw_dense(key, n_units, n_cols: int, n_pad: int) -> jax.Array:
    """Dense U[-1, 1) matrix (n_pad, n_cols), zero rows for padded units (feedback/input)."""
    values = 2.0 * uniform_rows(key, n_pad, n_cols) - 1.0
    return jnp.where(unit_mask(n_units, n_pad)[:, None], values, 0.0)
