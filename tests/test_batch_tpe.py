"""The batched TPE: its Parzen mixtures are Optuna's (up to the coordinates' constant), a
round's picks are those of a plain one-kernel-at-a-time constant liar, proposals stay in the
space, and the rounds close in on an optimum."""

import math

import numpy as np
import pytest
from optuna.distributions import CategoricalDistribution as Cat
from optuna.distributions import FloatDistribution as Float
from optuna.distributions import IntDistribution as Int
from scipy.stats import norm

from esnsweep.runtime import batch_tpe as bt

DISTS = {"radius": Float(0.4, 1.0), "units": Int(10, 20),
         "feedback": Float(1e-15, 1.0, log=True), "scaling": Cat([0.5, 1.0, 2.0]),
         "size": Int(50, 2000, log=True)}  # an integer axis of many values (gathered)


def draw(rng, k):
    return [{"radius": rng.uniform(0.4, 1.0), "units": int(rng.integers(10, 21)),
             "feedback": 10 ** rng.uniform(-15, 0), "scaling": [0.5, 1.0, 2.0][rng.integers(3)],
             "size": int(rng.integers(50, 2001))} for _ in range(k)]


def optuna_internal(params):
    return {k: np.array([p[k] if k != "scaling" else [0.5, 1.0, 2.0].index(p[k])
                         for p in params], dtype=float) for k in DISTS}


@pytest.mark.parametrize("m", [0, 1, 2, 7, 60])
def test_the_mixtures_are_optunas_parzen_estimators(m):
    """Against Optuna's own estimator (TPESampler's, multivariate), with its ramp of weights
    beyond 25 observations and many equal integers: the log densities differ by one
    constant, the Jacobian of the [0, 1] coordinates, which cancels in l / g."""
    parzen = pytest.importorskip("optuna.samplers._tpe.parzen_estimator")
    from optuna.samplers._tpe.sampler import default_weights

    rng = np.random.default_rng(m)
    space = bt.Space(DISTS)
    obs = draw(rng, m)
    ours = bt.Mixture(space, space.encode(obs), bt.ramp(m))
    theirs = parzen._ParzenEstimator(optuna_internal(obs), DISTS, parzen._ParzenEstimatorParameters(
        prior_weight=1.0, consider_magic_clip=True, consider_endpoints=False,
        weights=default_weights, multivariate=True))
    np.testing.assert_array_equal(bt.ramp(m), default_weights(m))
    cand = draw(rng, 400)
    diff = (ours.log_mass(space.encode(cand)) - math.log(ours.total)
            - theirs.log_pdf(optuna_internal(cand)))
    assert np.ptp(diff) < 1e-9


def _kernel(space, a, q, sigma, v):
    """A truncated normal kernel at q (width sigma) on [0, 1] at value v of axis a, plainly."""
    z = norm.cdf((1 - q) / sigma) - norm.cdf(-q / sigma)
    if a.kind == "float":
        return norm.pdf((v - q) / sigma) / sigma / z
    lo, hi = space.bins(a, np.array([v]))
    return (norm.cdf((hi[0] - q) / sigma) - norm.cdf((lo[0] - q) / sigma)) / z


def _reference_round(space, x, y, size, rng):
    """One round by the plain rule: every candidate's acquisition from the mixtures and a
    loop over the liars so far, each a kernel built here from the neighbour-gap rule."""
    order = np.argsort(y, kind="stable")
    k = bt.gamma(len(x))
    below, above = np.sort(order[:k]), np.sort(order[k:])
    lower = bt.Mixture(space, x[below], np.ones(k))
    upper = bt.Mixture(space, x[above], bt.ramp(len(above)))
    cand = lower.sample(rng, size * bt.CANDIDATES)
    log_l = lower.log_mass(cand) - math.log(lower.total)
    g = np.exp(upper.log_mass(cand))
    m = len(above)
    picks = []
    for t in range(size):
        best, best_acq = None, -np.inf
        for i in range(t * bt.CANDIDATES, (t + 1) * bt.CANDIDATES):
            mass = g[i]
            for p in picks:
                kv = 1.0
                for j, a in enumerate(space.axes):
                    if a.kind == "categorical":
                        e = 1.0 / (m + 2)
                        kv *= ((cand[i, j] == p[j]) + e) / (1 + len(a.choices) * e)
                        continue
                    obs = x[above][:, j] if a.kind == "float" else space.unit(a, x[above][:, j])
                    q = p[j] if a.kind == "float" else float(space.unit(a, np.array([p[j]]))[0])
                    smaller, larger = obs[obs < q], obs[obs > q]
                    left = max([o for o in obs if o <= q], default=0.0)
                    right = min([o for o in obs if o >= q], default=1.0)
                    gap = max(q - left, right - q)
                    if len(smaller) == 0:
                        gap = right - q
                    elif len(larger) == 0:
                        gap = q - left
                    sigma = min(max(gap, 1.0 / min(100.0, m + 3.0)), 1.0)
                    kv *= _kernel(space, a, q, sigma, cand[i, j])
                mass += kv
            acq = log_l[i] - math.log(mass / (upper.total + t))
            if acq > best_acq:
                best, best_acq = cand[i], acq
        picks.append(best)
    return np.array(picks)


@pytest.mark.parametrize("n", [12, 40])
def test_a_round_is_a_plain_constant_liar(n):
    """The vectorised round (liars prepared for every candidate, kept by index) picks what
    the plain loop picks, trial by trial; with 12 trials, picks beyond every above trial
    (the end-gap rule) are common."""
    space = bt.Space(DISTS)
    rng = np.random.default_rng(3)
    params = draw(rng, n)
    x = space.encode(params)
    y = np.array([p["radius"] + 0.01 * p["units"] for p in params])
    y[[3, 7]] = np.inf  # diverged trials: the worst
    ours = bt.propose(space, x, y, 12, np.random.default_rng(9))
    ref = _reference_round(space, x, y, 12, np.random.default_rng(9))
    np.testing.assert_array_equal(ours, ref)


def test_proposals_stay_in_the_space_and_follow_the_seed():
    space = bt.Space(DISTS)
    rng = np.random.default_rng(0)
    params = draw(rng, 300)
    x, y = space.encode(params), rng.random(300)
    for n in (0, 5, 300):  # start-up (uniform) and estimated rounds
        out = space.decode(bt.propose(space, x[:n], y[:n], 50, np.random.default_rng(1)))
        assert len(out) == 50
        for p in out:
            assert 0.4 <= p["radius"] <= 1.0 and 1e-15 <= p["feedback"] <= 1.0
            assert isinstance(p["units"], int) and 10 <= p["units"] <= 20
            assert isinstance(p["size"], int) and 50 <= p["size"] <= 2000
            assert p["scaling"] in (0.5, 1.0, 2.0)
        again = space.decode(bt.propose(space, x[:n], y[:n], 50, np.random.default_rng(1)))
        assert again == out
    np.testing.assert_array_equal(space.encode(space.decode(x)), x)


def test_rounds_close_in_on_the_optimum():
    """Minimising a bowl at radius 0.7, 15 units, feedback 1e-7, scaling 1: the fourth
    round's proposals lie far nearer the optimum than the first (uniform) round's, for
    minimising and, on the negated bowl, for maximising."""
    space = bt.Space({k: DISTS[k] for k in ("radius", "units", "feedback", "scaling")})

    def bowl(p):
        return ((p["radius"] - 0.7) / 0.6) ** 2 + ((p["units"] - 15) / 10) ** 2 \
            + ((math.log10(p["feedback"]) + 7) / 15) ** 2 + (p["scaling"] != 1.0)

    for sign in (1, -1):
        x, y = np.empty((0, 4)), np.empty(0)
        firsts = []
        for r in range(4):
            out = bt.propose(space, x, y, 32, np.random.default_rng([r, 5]), sign > 0)
            values = np.array([sign * bowl(p) for p in space.decode(out)])
            firsts.append(np.median(sign * values))
            x, y = np.vstack([x, out]), np.append(y, values)
        assert firsts[3] < 0.4 * firsts[0], firsts


def test_a_liars_width_is_that_of_one_more_observation():
    """A liar's width is the width ``_sigmas`` gives it among the above trials plus itself,
    where it falls inside them, below the smallest or above the largest."""
    rng = np.random.default_rng(4)
    for m in (0, 1, 2, 9, 150):
        obs = rng.uniform(0.2, 0.8, m)
        q = np.concatenate([rng.uniform(0, 1, 40), [0.01, 0.99]])
        got = bt._liar_sigmas(np.sort(obs), q, 1.0 / min(100.0, m + 3.0))
        want = [bt._sigmas(np.append(obs, v))[-1] for v in q]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
