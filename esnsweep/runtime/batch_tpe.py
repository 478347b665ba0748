"""esnsweep's batched TPE (``search.sampler=batch_tpe``, the default): the tree-structured
Parzen estimator of Optuna's ``TPESampler`` (multivariate, with the constant liar), proposing
a whole round of trials at once in NumPy instead of one Python ask per trial.

A round is proposed from the completed trials ``(x_t, y_t)``, ``t`` in trial order:

- **Split.** The best ``gamma(n) = min(ceil(n / 10), 25)`` trials are *below*, the others
  *above* (ties in trial order).
- **Estimators.** Each group is a Parzen mixture of product kernels, one per trial plus a
  prior kernel (weight 1, centred, as wide as the range)::

      p(x) = sum_i w_i prod_d k_id(x_d) / sum_i w_i

  The axes are mapped onto [0, 1]: a log axis in log space, an integer one from
  ``low - 1/2`` to ``high + 1/2``, so that each integer owns a bin.
  - A numerical axis gets a normal truncated to [0, 1]. Its ``sigma_id`` is the larger gap to
    its sorted neighbours (the end ones use their inner gap), clipped to
    ``[1 / min(100, n_kernels + 1), 1]``. An integer is scored by its bin's mass.
  - A categorical axis with V choices gets ``p_i(c) = (1[c = c_i] + e) / (1 + V e)``,
    where ``e = 1 / n_kernels``; the prior kernel is uniform.
  - The weights are 1 below. Above they follow Optuna's ramp: older trials weigh less,
    down to ``1/n``, and the newest 25 weigh 1.
- **Proposals.** Each of the round's B trials draws 24 candidates from the below mixture
  ``l``. It takes the candidate with the largest ``log l(x) - log g_j(x)``. Here ``g_j`` is
  the above mixture plus one kernel of weight 1 at each trial the round picked before it:
  the constant liar, which spreads a round out instead of proposing one point B times. A
  liar kernel's width is the neighbour-gap rule's among the above trials.
- **Start-up.** With fewer than 10 completed trials, a round is drawn uniformly (in the
  mapped coordinates).

Optuna's sampler does this per ask. It rebuilds both mixtures in Python from every trial:
17-34 ms an ask after 2,048 trials, 107-158 ms after 10,000 (``benchmarks/search.py``, this
2-core VM). Here a round costs one matrix product and one log-sum-exp of ``(B x 24) x n``
entries, plus one small product per trial for the liars: 0.4-0.5 and 0.9-1.6 ms a trial.
Two simplifications follow from proposing a round at once. The liars do not narrow the
widths of the above kernels near them, and the ramp's weights are those at the round's
start.

A round's random numbers come from ``(seed, the number of its first trial)``. So its
proposals are a function of the seed and of the completed trials. A search resumed after
a kill asks exactly what the uninterrupted one asked.

All densities are in the mapped coordinates. A log axis's Jacobian is common to ``l`` and
``g`` and cancels in their ratio.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.special import ndtr, ndtri

CANDIDATES = 24   # per trial, as Optuna's n_ei_candidates
STARTUP = 10      # completed trials before the estimators replace uniform draws
PRIOR = 1.0       # the prior kernel's weight
BLOCK = 1 << 18   # entries per block of the (candidates x kernels) matrix: 2 MiB
ONE_HOT = 64      # a discrete axis of at most this many distinct values joins the product
_LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


def gamma(n: int) -> int:
    """Trials in the below group of ``n`` completed ones (Optuna's default)."""
    return min(math.ceil(0.1 * n), 25)


def ramp(n: int) -> np.ndarray:
    """The above group's weights in trial order (Optuna's ``default_weights``)."""
    if n < 25:
        return np.ones(n)
    return np.concatenate([np.linspace(1.0 / n, 1.0, num=n - 25), np.ones(25)])


class Axis(NamedTuple):
    name: str
    kind: str             # "float" | "int" | "categorical"
    low: float = 0.0
    high: float = 1.0
    log: bool = False
    choices: tuple = ()


class Space:
    """The searched axes and their internal coordinates (``(n, d)`` arrays): a float axis as
    its position in [0, 1], an integer as its value, a categorical axis as its choice's index.
    Built from Optuna distributions (``FloatDistribution``, ``IntDistribution`` with step 1,
    ``CategoricalDistribution``)."""

    def __init__(self, distributions: dict):
        self.axes = []
        for name, d in distributions.items():
            if hasattr(d, "choices"):
                self.axes.append(Axis(name, "categorical", choices=tuple(d.choices)))
            else:
                kind = "float" if isinstance(d.low, float) else "int"
                self.axes.append(Axis(name, kind, float(d.low), float(d.high), bool(d.log)))

    def _span(self, a: Axis) -> tuple[float, float]:
        lo, hi = (a.low, a.high) if a.kind == "float" else (a.low - 0.5, a.high + 0.5)
        return (math.log(lo), math.log(hi)) if a.log else (lo, hi)

    def unit(self, a: Axis, v: np.ndarray) -> np.ndarray:
        """Numerical values of axis ``a`` mapped onto [0, 1]."""
        lo, hi = self._span(a)
        t = np.log(v) if a.log else np.asarray(v, dtype=float)
        return (t - lo) / (hi - lo) if hi > lo else np.full_like(t, 0.5)

    def value(self, a: Axis, u: np.ndarray) -> np.ndarray:
        """The inverse of ``unit``; an integer axis rounds to its nearest value in range."""
        lo, hi = self._span(a)
        t = lo + np.clip(u, 0.0, 1.0) * (hi - lo)
        v = np.exp(t) if a.log else t
        return v if a.kind == "float" else np.clip(np.round(v), a.low, a.high)

    def bins(self, a: Axis, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The [0, 1] interval of each integer value of axis ``a``."""
        return self.unit(a, v - 0.5), self.unit(a, v + 0.5)

    def encode(self, params: list[dict]) -> np.ndarray:
        x = np.empty((len(params), len(self.axes)))
        for j, a in enumerate(self.axes):
            col = [p[a.name] for p in params]
            if a.kind == "categorical":
                x[:, j] = [a.choices.index(c) for c in col]
            elif a.kind == "float":
                x[:, j] = self.unit(a, np.asarray(col, dtype=float))
            else:
                x[:, j] = col
        return x

    def decode(self, x: np.ndarray) -> list[dict]:
        cols = []
        for j, a in enumerate(self.axes):
            if a.kind == "categorical":
                cols.append([a.choices[int(i)] for i in x[:, j]])
            elif a.kind == "float":
                cols.append([float(v) for v in self.value(a, x[:, j])])
            else:
                cols.append([int(v) for v in x[:, j]])
        return [{a.name: c[i] for a, c in zip(self.axes, cols)} for i in range(len(x))]

    def uniform(self, rng: np.random.Generator, size: int) -> np.ndarray:
        x = np.empty((size, len(self.axes)))
        for j, a in enumerate(self.axes):
            u = rng.random(size)
            if a.kind == "categorical":
                x[:, j] = np.minimum((u * len(a.choices)).astype(int), len(a.choices) - 1)
            elif a.kind == "float":
                x[:, j] = u
            else:
                x[:, j] = self.value(a, u)
        return x


def _sigmas(mu: np.ndarray) -> np.ndarray:
    """Optuna's kernel widths of observations ``mu`` (m,) in [0, 1]: the larger gap to the
    sorted neighbours (the ends of [0, 1] count), the two end observations their inner gap,
    clipped to ``[1 / min(100, m + 2), 1]``."""
    m = len(mu)
    order = np.argsort(mu)  # Optuna's sort: which of equal observations gets a gap follows it
    e = np.concatenate([[0.0], mu[order], [1.0]])
    s = np.maximum(e[1:-1] - e[:-2], e[2:] - e[1:-1])
    if m >= 2:
        s[0], s[-1] = e[2] - e[1], e[-2] - e[-3]
    out = np.empty(m)
    out[order] = s
    return np.clip(out, 1.0 / min(100.0, m + 2.0), 1.0)


def _log_mass(lo: np.ndarray, hi: np.ndarray, mu, sigma) -> np.ndarray:
    """log of a normal's mass on [lo, hi], from the nearer tail (no cancellation)."""
    a, b = (lo - mu) / sigma, (hi - mu) / sigma
    upper = a > 0
    m = np.where(upper, ndtr(-a) - ndtr(-b), ndtr(b) - ndtr(a))
    return np.log(np.maximum(m, 1e-300))


class Mixture:
    """The Parzen mixture of observations ``x`` (m, d) with weights ``w`` (m,), plus the
    prior kernel: ``log_mass(x) = log sum_i w_i prod_d k_id(x_d)`` and ``total = sum_i w_i``.
    """

    def __init__(self, space: Space, x: np.ndarray, w: np.ndarray):
        self.space, self.m = space, len(x)
        n = self.m + 1
        self.logw = np.log(np.append(w, PRIOR))
        self.total = float(np.sum(w) + PRIOR)
        self.mu, self.sigma, self.logz = {}, {}, {}
        self.obs = {}
        for j, a in enumerate(space.axes):
            if a.kind == "categorical":
                self.obs[j] = x[:, j].astype(int)
                continue
            u = x[:, j] if a.kind == "float" else space.unit(a, x[:, j])
            self.mu[j] = np.append(u, 0.5)
            self.sigma[j] = np.append(_sigmas(u), 1.0) if self.m else np.ones(1)
            self.logz[j] = _log_mass(np.zeros(n), np.ones(n), self.mu[j], self.sigma[j])
        self.eps = PRIOR / n

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` draws (size, d): a kernel by weight, then each axis from it."""
        k = rng.choice(self.m + 1, size=size, p=np.exp(self.logw) / self.total)
        x = np.empty((size, len(self.space.axes)))
        for j, a in enumerate(self.space.axes):
            u = rng.random(size)
            if a.kind == "categorical":
                v = len(a.choices)
                draw = np.minimum((rng.random(size) * v).astype(int), v - 1)
                keep = (k < self.m) & (u < 1.0 / (1.0 + v * self.eps))
                x[:, j] = np.where(keep, self.obs[j][np.minimum(k, self.m - 1)] if self.m
                                   else 0, draw)
                continue
            mu, sigma = self.mu[j][k], self.sigma[j][k]
            lo, hi = ndtr(-mu / sigma), ndtr((1.0 - mu) / sigma)
            y = np.clip(mu + sigma * ndtri(lo + u * (hi - lo)), 0.0, 1.0)
            x[:, j] = y if a.kind == "float" else self.space.value(a, y)
        return x

    def _table(self, j: int, a: Axis, values: np.ndarray) -> np.ndarray:
        """log k_ij(v) for the distinct values ``values`` (U,) of a discrete axis: (U, n)."""
        if a.kind == "categorical":
            return self._categorical(j, len(a.choices), values)
        lo, hi = self.space.bins(a, values)
        out = np.empty((len(values), self.m + 1))
        step = max(1, BLOCK // (self.m + 1))  # an axis of thousands of integers: in blocks
        for s in range(0, len(values), step):
            out[s:s + step] = _log_mass(lo[s:s + step, None], hi[s:s + step, None],
                                        self.mu[j][None, :], self.sigma[j][None, :])
        return out - self.logz[j][None, :]

    def _categorical(self, j: int, v: int, values: np.ndarray) -> np.ndarray:
        hit = values[:, None] == self.obs[j][None, :]
        obs = np.log((hit + self.eps) / (1.0 + v * self.eps))
        return np.concatenate([obs, np.full((len(values), 1), -math.log(v))], axis=1)

    def log_mass(self, x: np.ndarray) -> np.ndarray:
        """``log sum_i w_i prod_d k_id(x_d)`` of each row of ``x`` (C, d): (C,).

        Every kernel's log value is one matrix product ``F @ A`` (C x n): a float axis gives
        the columns ``[x^2, x]`` of ``F`` against ``[-1/(2 s^2), mu/s^2]``, a discrete axis
        of few distinct values their one-hot columns against its table ``log k_i(v)``, and a
        column of ones the kernels' constants. A discrete axis of many distinct values is
        added from its table by row. The log-sum-exp is shifted by a bound of every entry,
        not each row's maximum: the prior kernel (the largest weight, width 1) keeps every
        row's sum far above e^-700, where the entries are clipped."""
        cols, rows_a, gathered = [], [], []
        const = self.logw.copy()
        bound = np.zeros(len(const))
        for j, a in enumerate(self.space.axes):
            if a.kind == "float":
                mu, s2 = self.mu[j], self.sigma[j] ** 2
                const -= 0.5 * mu * mu / s2 + np.log(self.sigma[j]) + _LOG_SQRT_2PI + self.logz[j]
                bound += 0.5 * mu * mu / s2  # the Gaussian exponent's largest value, 0
                cols += [x[:, j] * x[:, j], x[:, j]]
                rows_a += [-0.5 / s2, mu / s2]
                continue
            values, inverse = np.unique(x[:, j], return_inverse=True)
            inverse = inverse.ravel()
            table = self._table(j, a, values)
            bound += table.max(axis=0)
            if len(values) <= ONE_HOT:
                cols += list(inverse[None, :] == np.arange(len(values))[:, None])
                rows_a += list(table)
            else:
                gathered.append((table, inverse))
        shift = float(np.max(const + bound))
        f = np.column_stack([*cols, np.ones(len(x))])
        a_mat = np.vstack([*rows_a, const - shift])
        out = np.empty(len(x))
        step = max(16, BLOCK // a_mat.shape[1])
        buf = np.empty((min(step, len(x)), a_mat.shape[1]))  # cache-sized, reused
        for s in range(0, len(x), step):
            rows = slice(s, s + step)
            block = buf[:len(f[rows])]
            np.matmul(f[rows], a_mat, out=block)
            for table, inverse in gathered:
                block += table[inverse[rows]]
            np.maximum(block, -700.0, out=block)  # e^-700 is still normal: exp runs 5-25x
            np.exp(block, out=block)              # slower on underflow and subnormals
            out[rows] = np.log(block.sum(axis=1))
        return out + shift


def _liar_sigmas(srt: np.ndarray, q: np.ndarray, minsigma: float) -> np.ndarray:
    """The width of one more observation at each of ``q`` (k,) among the sorted
    observations ``srt`` (m,), by ``_sigmas``'s rule: the larger gap to its neighbours, the
    inner one where it would be the smallest or the largest."""
    m = len(srt)
    first, past = np.searchsorted(srt, q, "left"), np.searchsorted(srt, q, "right")
    padded = np.concatenate([[0.0], srt, [1.0]])
    left, right = padded[past], padded[first + 1]  # largest <= q, smallest >= q
    gap = np.maximum(q - left, right - q)
    if m:
        gap = np.where(first == 0, right - q, np.where(past == m, q - left, gap))
    return np.clip(gap, minsigma, 1.0)


class _Liars:
    """The kernels of a round's trials asked but not told, each one more above observation
    (weight 1), its widths by the neighbour-gap rule among the above trials. A liar is one
    of the candidates ``cand`` (C, d), so every candidate's liar kernel is prepared at once:
    ``add(i)`` keeps candidate ``i``'s, and ``log_sum(rows)`` is the log of the kept
    kernels' sum at ``cand[rows]`` (-inf while none is kept)."""

    def __init__(self, space: Space, above: np.ndarray, cand: np.ndarray, size: int):
        self.space, self.cand, self.picked = space, cand, []
        self.kept_x = np.zeros((size, cand.shape[1]))
        self.kept_value = {j: np.zeros(size, dtype=np.int64) for j, a in enumerate(space.axes)
                           if a.kind == "int"}
        m = len(above)
        self.eps = PRIOR / (m + 2)
        minsigma = 1.0 / min(100.0, m + 3.0)
        kinds = [a.kind for a in space.axes]
        self.floats = [j for j, k in enumerate(kinds) if k == "float"]
        self.ints = [j for j, k in enumerate(kinds) if k == "int"]
        self.categoricals = [j for j, k in enumerate(kinds) if k == "categorical"]
        self.const = np.zeros(len(cand))  # each candidate's kernel's constant terms
        self.cand_f = np.ascontiguousarray(cand[:, self.floats])  # the float axes, by kernel
        self.inv_sigma = np.ones_like(self.cand_f)
        for i, j in enumerate(self.floats):
            q = cand[:, j]
            sigma = _liar_sigmas(np.sort(above[:, j]), q, minsigma)
            self.inv_sigma[:, i] = 1.0 / sigma
            self.const -= (np.log(sigma) + _LOG_SQRT_2PI
                           + _log_mass(np.zeros(1), np.ones(1), q, sigma))
        f = self.cand_f
        self.features = np.column_stack([f * f, f, np.ones(len(cand))])
        self.kept = np.zeros((2 * len(self.floats) + 1, size))
        self.top = -np.inf  # the kept kernels' largest constant: every entry's bound
        for j in self.categoricals:
            self.const -= math.log(1.0 + len(space.axes[j].choices) * self.eps)
        # An integer axis: the liar at each distinct value u, at each distinct value v.
        self.value_of, self.mass = {}, {}
        for j in self.ints:
            a = space.axes[j]
            values, inverse = np.unique(cand[:, j], return_inverse=True)
            q = space.unit(a, values)
            sigma = _liar_sigmas(np.sort(space.unit(a, above[:, j])), q, minsigma)
            lo, hi = space.bins(a, values)
            self.value_of[j] = inverse.ravel()
            self.mass[j] = (_log_mass(lo[None, :], hi[None, :], q[:, None], sigma[:, None])
                            - _log_mass(np.zeros(1), np.ones(1), q, sigma)[:, None])

    def add(self, i: int) -> None:
        """Keep candidate ``i``'s kernel: its column of ``[-s^2/2, q s^2, const - |q s|^2/2]``
        (``s = 1 / sigma``) against the candidates' ``[x^2, x, 1]``."""
        t, q, s2 = len(self.picked), self.cand_f[i], self.inv_sigma[i] ** 2
        self.picked.append(i)
        self.top = max(self.top, float(self.const[i]))
        self.kept_x[t] = self.cand[i]
        self.kept[:, t] = np.concatenate([-0.5 * s2, q * s2,
                                          [self.const[i] - 0.5 * float(np.dot(q * q, s2))]])
        for j in self.ints:
            self.kept_value[j][t] = self.value_of[j][i]

    def log_sum(self, rows: slice) -> np.ndarray:
        t = len(self.picked)
        if not t:
            return np.full(rows.stop - rows.start, -np.inf)
        lk = self.features[rows] @ self.kept[:, :t]
        for j in self.ints:
            lk += self.mass[j][self.kept_value[j][:t]][:, self.value_of[j][rows]].T
        for j in self.categoricals:
            lk += np.log((self.cand[rows, j, None] == self.kept_x[None, :t, j]) + self.eps)
        top = self.top  # the other terms are <= 0
        lk -= top
        np.maximum(lk, -700.0, out=lk)
        return np.log(np.exp(lk, out=lk).sum(axis=1)) + top


def propose(space: Space, x: np.ndarray, y: np.ndarray, size: int,
            rng: np.random.Generator, minimize: bool = True) -> np.ndarray:
    """``size`` new trials (size, d) in ``space``'s coordinates from the completed trials
    ``x`` (n, d) with values ``y`` (n,) in trial order (+-inf allowed: the worst)."""
    n = len(x)
    if n < STARTUP or not space.axes:
        return space.uniform(rng, size)
    order = np.argsort(y if minimize else -y, kind="stable")
    k = gamma(n)
    below, above = np.sort(order[:k]), np.sort(order[k:])
    lower = Mixture(space, x[below], np.ones(k))
    upper = Mixture(space, x[above], ramp(len(above)))
    cand = lower.sample(rng, size * CANDIDATES)
    score = lower.log_mass(cand) - math.log(lower.total)
    g = upper.log_mass(cand)  # log of the above mixture's unnormalised mass
    liars = _Liars(space, x[above], cand, size)
    for t in range(size):
        rows = slice(t * CANDIDATES, (t + 1) * CANDIDATES)
        acq = score[rows] - (np.logaddexp(g[rows], liars.log_sum(rows))
                             - math.log(upper.total + t))
        liars.add(t * CANDIDATES + int(np.argmax(acq)))
    return cand[liars.picked]
